"""The nominal bracing stance between two parallel walls: the demo's and the tests' starting point."""

from __future__ import annotations

from planner import scenarios
from planner.posture import nominal_stance as nominal_toes
from planner.robot import Hexapod
from planner.stance import Stance


def nominal_stance(hexapod: Hexapod, wall_gap: float = scenarios.WALL_GAP, mu: float = 1.0,
                   in_stance=None) -> Stance:
    """The start stance of :func:`planner.scenarios.parallel` walls ``wall_gap`` apart [m]: body
    level at the scenario's start, toes at the workspace centres moved onto the walls (the same
    placement the posture planner starts from, :func:`planner.posture.nominal_stance`)."""
    terrain = scenarios.parallel(gap=wall_gap, mu=mu)
    toes, regions, _ = nominal_toes(terrain, terrain.start_com, params=hexapod.params)
    normals = [terrain.region(name).normal for name in regions]
    return Stance.from_pose(hexapod, toes, normals, terrain.start_com, in_stance=in_stance, mu=mu)
