"""The walls of a :class:`~planner.Terrain` as the simulator builds them: each box's friction and
its offset.

The planner puts a toe's point (the toe sphere's centre) on a contact region, so every simulated
box carrying regions sits ``toe_radius`` further out, along its regions' normal, than the
terrain's box (:func:`wall_offsets`): a toe whose centre is on a region then touches the wall.
PyBullet has one friction coefficient per body: a box gets the ``mu`` of the regions lying on it
(:func:`wall_friction`).
"""

from __future__ import annotations

import warnings

import numpy as np

from planner import Box, Terrain


def _box_holds(box: Box, point: np.ndarray, tol: float = 1e-6) -> bool:
    local = box.rotation().T @ (point - box.center)
    return bool(np.all(np.abs(local) <= box.half_extents + tol))


def wall_friction(terrain: Terrain) -> list[float]:
    """The friction coefficient ``mu`` of each of ``terrain.boxes``, from the regions lying on it.

    A box carrying no region (an obstacle's side, say) gets the terrain's smallest ``mu``; a box
    carrying regions of different ``mu`` gets the smallest of them, with a warning (PyBullet has
    one friction coefficient per body).
    """
    smallest = min(r.mu for r in terrain.regions)
    result = []
    for box in terrain.boxes:
        mus = {r.mu for r in terrain.regions if all(_box_holds(box, v) for v in r.vertices)}
        if len(mus) > 1:
            warnings.warn(f"box {box.name!r} carries regions of different friction {sorted(mus)}; the "
                          "simulator uses the smallest: split the box to give each region its own",
                          stacklevel=2)
        result.append(min(mus) if mus else smallest)
    return result


def wall_offsets(terrain: Terrain, distance: float) -> list[np.ndarray]:
    """Displacement of each of ``terrain.boxes`` that moves its contact faces ``distance`` [m] outward.

    A box carrying regions moves by ``-distance`` along their (mean) inward normal, away from the
    robot; a box carrying none (an obstacle between the walls) stays. Returns (3,) vectors [m].
    """
    result = []
    for box in terrain.boxes:
        normals = [r.normal for r in terrain.regions if all(_box_holds(box, v) for v in r.vertices)]
        if not normals:
            result.append(np.zeros(3))
            continue
        mean = np.mean(normals, axis=0)
        result.append(-distance * mean / np.linalg.norm(mean))
    return result

