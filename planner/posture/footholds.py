"""Where the toes stand when the legs are at rest: the posture planner's start and goal stances.

Each toe goes to its leg's workspace centre moved to the nearest point of a region of its wall
(:func:`nearest_footholds`); :func:`nominal_stance` is that stance between the paper's parallel
walls as a :class:`~planner.model.stance.Stance`, the starting point of demos, tests and benches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.legs import N_LEGS, wall_of
from planner.model.robot import Hexapod, HexapodParams
from planner.model.rotation import rotation_matrix
from planner.model.stance import Stance
from planner.terrain import scenarios
from planner.terrain.walls import ContactRegion, Terrain


@dataclass(frozen=True, eq=False)
class Footholds:
    """The nearest footholds of a body pose.

    Attributes:
        toes: toe positions, world frame, (6, 3) [m].
        regions: the name of each toe's region, 6 names.
        distances: each toe's distance from its workspace centre, (6,) [m]; a leg whose distance
            exceeds ``params.workspace_radius`` cannot reach its wall from this body pose.
    """

    toes: np.ndarray
    regions: tuple[str, ...]
    distances: np.ndarray


def closest_point_in_region(region: ContactRegion, point: np.ndarray) -> np.ndarray:
    """The point of the (convex, planar) region closest to ``point`` (3,) [m]."""
    n, d = region.plane()
    projected = point - (n @ point - d) * n
    a, b = region.halfspaces()
    if np.all(a @ projected - b <= 1e-12):
        return projected
    best, best_distance = None, np.inf
    vertices = region.vertices
    for start, end in zip(vertices, np.roll(vertices, -1, axis=0)):
        edge = end - start
        t = np.clip((projected - start) @ edge / (edge @ edge), 0.0, 1.0)
        candidate = start + t * edge
        distance = np.linalg.norm(candidate - projected)
        if distance < best_distance:
            best, best_distance = candidate, distance
    return best


def nearest_footholds(terrain: Terrain, com, rpy=(0.0, 0.0, 0.0), params: HexapodParams | None = None
                      ) -> Footholds:
    """Toes at the workspace centres, moved to the nearest point of a region of each leg's wall.

    Args:
        terrain: the walls.
        com: body centre of mass, (3,) [m].
        rpy: body roll, pitch, yaw, (3,) [rad] (exact rotation).
        params: the robot; default :class:`HexapodParams`.
    """
    params = params if params is not None else HexapodParams()
    com = np.asarray(com, dtype=float)
    workspace = params.workspace_centers()
    key = (tuple((r.name, r.wall, r.vertices.tobytes(), r.normal.tobytes()) for r in terrain.regions),
           com.tobytes(), np.asarray(rpy, dtype=float).tobytes(), workspace.tobytes())
    known = _FOOTHOLDS.get(key)
    if known is None:
        if len(_FOOTHOLDS) > 1024:
            _FOOTHOLDS.clear()
        known = _FOOTHOLDS[key] = _nearest(terrain, com + workspace @ rotation_matrix(rpy).T)
    return Footholds(known.toes.copy(), known.regions, known.distances.copy())


_FOOTHOLDS: dict[tuple, Footholds] = {}
"""Footholds already found, by the regions' geometry and the pose: every re-plan of an episode aims
at the same goal stance (~2 ms each)."""


def clear_foothold_cache() -> None:
    """Forget the footholds found so far (a benchmark timing first solves clears it before each)."""
    _FOOTHOLDS.clear()


def _nearest(terrain: Terrain, centers: np.ndarray) -> Footholds:
    """Each toe at the point of a region of its wall nearest its workspace centre (6, 3) [m]."""
    toes, names, distances = np.zeros((N_LEGS, 3)), [], np.zeros(N_LEGS)
    for leg in range(N_LEGS):
        best = None
        for region in terrain.regions_on(wall_of(leg)):
            point = closest_point_in_region(region, centers[leg])
            distance = np.linalg.norm(point - centers[leg])
            if best is None or distance < best[0] - 1e-12:
                best = (distance, point, region.name)
        distances[leg], toes[leg], name = best
        names.append(name)
    return Footholds(toes, tuple(names), distances)


def nominal_stance(hexapod: Hexapod, wall_gap: float = scenarios.WALL_GAP, mu: float = 1.0,
                   in_stance=None) -> Stance:
    """The start stance of :func:`planner.terrain.scenarios.parallel` walls ``wall_gap`` apart [m]:
    body level at the scenario's start, toes at their :func:`nearest_footholds`."""
    terrain = scenarios.parallel(gap=wall_gap, mu=mu)
    footholds = nearest_footholds(terrain, terrain.start_com, params=hexapod.params)
    normals = [terrain.region(name).normal for name in footholds.regions]
    return Stance.from_pose(hexapod, footholds.toes, normals, terrain.start_com, in_stance=in_stance, mu=mu)
