"""The footholds as the gait executes them: kept a margin inside their contact regions and moved
with the walls when the gap is randomised (:func:`executed_plan`), and where each toe actually
stands once it is on the wall (:class:`MeasuredFootholds`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from planner import ClimbPlan

FOOTHOLD_MARGIN = 0.02
"""Executed footholds are kept this far inside their contact region's edges [m]. The posture
planner's optima sit on region edges (vertices of its feasible set), and a toe sphere centred on a
region edge that is also a solid's edge (the step's lower edge) rests on that edge: the contact
normal tilts and the toe rolls off it. A toe radius plus 5 mm keeps the sphere on the face."""


def _inside(point: np.ndarray, a: np.ndarray, b: np.ndarray, margin: float) -> np.ndarray:
    """``point`` moved into ``{p : a p <= b - margin}`` (in-plane unit edge normals ``a``), by a few
    passes of projections onto the violated edges (exact for rectangles)."""
    p = point.copy()
    for _ in range(4):
        excess = a @ p - (b - margin)
        if np.all(excess <= 1e-12):
            break
        for row, e in zip(a, excess):
            if e > 0:
                p -= e * row
    return p


class MeasuredFootholds:
    """Where each toe stands on its wall, as measured: the gait executor's targets for the toes on
    the wall (:meth:`GaitController.joint_targets`). A toe's foothold is its measured position
    while it presses with at least ``load`` [N]; it is kept while the toe is unloaded (so that
    the leg still reaches for the wall), and unknown (NaN: the plan's) from lift-off until the
    toe touches its new foothold: from the first contact of its landing on, the touchdown point
    (so that the landing leg does not pull its toe along the wall toward the planned point).
    """

    def __init__(self, load: float) -> None:
        self.load = float(load)
        self.positions = np.full((6, 3), np.nan)
        """Each toe's foothold, world frame, (6, 3) [m]; NaN rows where not known."""

    def reset(self, toes: np.ndarray) -> None:
        """Start an episode with the toes (6, 3) [m] on their footholds."""
        self.positions = np.array(toes, dtype=float)

    def update(self, swing_leg: int, phase: str, in_stance: np.ndarray, toes: np.ndarray,
               normal: list[float]) -> None:
        """After a control step: ``swing_leg`` and ``phase`` of the step's command, its stance mask,
        the measured toe positions (6, 3) [m] and normal force magnitudes (6) [N]."""
        if swing_leg >= 0 and phase in ("retract", "move", "approach"):
            self.positions[swing_leg] = np.nan
        for leg, (used, force) in enumerate(zip(in_stance.tolist(), normal)):
            landing = leg == swing_leg and phase == "preload" and force > 0.0
            if used and (force >= self.load or landing):
                self.positions[leg] = toes[leg]


def executed_plan(plan: ClimbPlan, widen: float = 0.0, margin: float = FOOTHOLD_MARGIN) -> ClimbPlan:
    """The plan as the controller executes it: every foothold kept ``margin`` [m] inside its region
    (:data:`FOOTHOLD_MARGIN`), then moved ``widen`` [m] outward along its wall normal (a gap
    ``2 widen`` wider than planned, randomisation). Forces and safety factors are the plan's."""
    edges = {r.name: r.halfspaces() for r in plan.terrain.regions}
    normals = {r.name: r.normal for r in plan.terrain.regions}

    def place(toes: np.ndarray, names) -> np.ndarray:
        out = np.array([_inside(toe, *edges[name], margin) for toe, name in zip(toes, names)])
        return out - widen * np.array([normals[name] for name in names])

    toes = np.array([place(t, names) for t, names in zip(plan.toes, plan.regions)])
    instant_toes = np.array([place(t, names) for t, names in zip(plan.instant_toes, plan.instant_regions)])
    return dataclasses.replace(plan, toes=toes, instant_toes=instant_toes)
