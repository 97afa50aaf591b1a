"""The payload weighed from the measured contact forces: what ``expert_knowledge="estimated"`` knows.

Braced between the walls, the robot hangs on its toes: the vertical components of the forces the
walls exert on them sum to ``(m + payload) (g + a_z)``, ``m`` the robot's own mass and ``a_z`` its
centre of mass's vertical acceleration. A first-order low-pass of ``sum_i f_z,i / g - m`` over
``time_constant`` seconds averages the climb's small accelerations (they change sign within a
round) and the transients of landings and lift-offs out. The estimate starts from the payload the
plan was made for and never goes below zero (a payload cannot lift the robot). A robot would
measure the forces from its joint torques through ``J^-T``; here they are the simulator's.
"""

from __future__ import annotations

import math

import numpy as np

from climb_env.errors import InvalidValueError


class PayloadEstimator:
    """A low-passed payload estimate from the measured contact forces.

    Args:
        robot_mass: the robot's own mass ``m``, legs included [kg].
        gravity: ``g`` [m/s^2], along the world's -z.
        dt: the time between two updates (the control step) [s].
        time_constant: the low-pass's time constant [s]; larger is steadier and slower.
    """

    def __init__(self, robot_mass: float, gravity: float, dt: float, time_constant: float) -> None:
        for name, value in (("robot_mass", robot_mass), ("gravity", gravity), ("dt", dt),
                            ("time_constant", time_constant)):
            if not (math.isfinite(value) and value > 0):
                raise InvalidValueError(name, value, "be positive")
        self.robot_mass = float(robot_mass)
        self.gravity = float(gravity)
        self.blend = 1.0 - math.exp(-dt / time_constant)
        """The weight of each new measurement in the estimate (the low-pass discretised exactly)."""
        self.payload = 0.0
        """The current estimate [kg]."""

    def reset(self, payload: float) -> None:
        """Start an episode from ``payload`` [kg] (the plan's)."""
        self.payload = max(float(payload), 0.0)

    def update(self, forces: np.ndarray) -> None:
        """One control step's measurement: ``forces`` (6, 3) the walls' forces on the toes [N, world
        frame]. A non-finite measurement is skipped (the episode is ending anyway)."""
        carried = float(np.sum(forces[:, 2])) / self.gravity - self.robot_mass
        if math.isfinite(carried):
            self.payload = max(self.payload + self.blend * (carried - self.payload), 0.0)
