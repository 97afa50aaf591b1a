"""The body's turn away from its planned orientation, low-pass filtered: what the swinging toe follows.

The swinging toe hangs 0.3-0.7 m from the body's centre, so a body turned 1 deg off its plan carries
it ~1 cm off its path (:meth:`climb_env.gait.GaitController.joint_targets`, ``body_turn``). Followed
step by step, the turn closes a loop: a body rocked by the stance forces (a random agent's, inside
the safety filter) swings the leg with it, the leg's (and its rotors') inertia pushes back on the
body, and the rocking grows until a stance toe slides. A first-order low-pass keeps the slow turn
the toe must follow (a body sagging 18 mrad while a leg swings over a gap) and drops the rocking:

    turn <- turn + dt / (time_constant + dt) (measured - turn)

with ``measured`` the rotation vector of ``R_measured R_planned^T`` (world frame).
"""

from __future__ import annotations

import numpy as np

from planner.model import rotation_vector


class TurnFilter:
    """First-order low-pass of the body's turn from its planned orientation.

    Args:
        time_constant: of the low-pass [s] (0: the measured turn, unfiltered).
        dt: the control step [s].
    """

    def __init__(self, time_constant: float, dt: float) -> None:
        self.time_constant = float(time_constant)
        self.dt = float(dt)
        self._blend = dt / (self.time_constant + dt)
        self.turn: np.ndarray | None = None
        """The filtered turn, (3,) [rad, rotation vector, world frame]; None before the first update."""

    def reset(self) -> None:
        """Forget the state (a new episode): the next update starts from its measurement."""
        self.turn = None

    def update(self, measured_rotation: np.ndarray, planned_rotation: np.ndarray) -> np.ndarray:
        """Take one control step's measured and planned body orientations (3, 3) and return the
        filtered turn (3,) [rad] that carries the planned orientation to the measured one."""
        relative = np.asarray(measured_rotation) @ np.asarray(planned_rotation).T
        measured = rotation_vector(relative)
        if self.turn is None:
            self.turn = measured
        else:
            self.turn = self.turn + self._blend * (measured - self.turn)
        return self.turn.copy()
