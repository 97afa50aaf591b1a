"""The nominal bracing stance between two walls: the demo's and the tests' starting point."""

from __future__ import annotations

import numpy as np

from planner.robot import LEFT_LEGS, N_LEGS, Hexapod
from planner.stance import Stance


def nominal_stance(hexapod: Hexapod, wall_gap: float = 1.23, mu: float = 1.0,
                   in_stance=None, com=(0.0, 0.0, 0.0)) -> Stance:
    """Toes at the workspace centres' projections onto two parallel walls ``wall_gap`` apart [m].

    The body is level with its centre of mass at ``com`` (3,) [m]; the left wall is at
    ``x = com_x - wall_gap / 2``.
    """
    com = np.asarray(com, dtype=float)
    toes = hexapod.params.workspace_centers() + com
    side = np.array([-1.0 if leg in LEFT_LEGS else 1.0 for leg in range(N_LEGS)])
    toes[:, 0] = com[0] + side * wall_gap / 2
    normals = np.zeros((N_LEGS, 3))
    normals[:, 0] = -side
    return Stance.from_pose(hexapod, toes, normals, com, in_stance=in_stance, mu=mu)
