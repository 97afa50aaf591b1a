"""The footholds as the gait executes them: kept a margin inside their contact regions, and moved
with the walls when the gap is randomised."""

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
