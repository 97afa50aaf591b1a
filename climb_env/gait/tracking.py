"""Closed-loop tracking of the commanded contact forces: an integral admittance on the wall set-points.

The servo set-points realise a commanded force ``f`` through the stiffness model (eq. 1-6 with the
planner's nominal servo gains). When the robot differs from the model (servos softer or stiffer than
modelled, a leg's load-dependent geometry, a toe standing millimetres off its foothold) the walls
push back with some other force, and an open loop never learns it. The tracker measures the error
between the force each toe on the wall was asked for and the one its wall exerts, and integrates it
into a correction of the next command, per toe and in the world frame:

    c <- clip(c + gain (f_commanded - f_measured), limit),    command = f + c

It starts from zero for a toe each time the toe joins the stance (lands), so a correction never
carries over from one foothold to the next. The forces a robot measures would come from its joint
torques through ``J^-T``; here they are the simulator's contact forces.
"""

from __future__ import annotations

import numpy as np

from planner import N_LEGS


class ForceTracking:
    """The per-toe integral of the force error: the correction of each toe's next command.

    Args:
        gain: fraction of the error added to the correction per control step (0: off; 1: the
            whole error at once).
        limit: largest correction per toe [N] (its norm); bounds what a sensing glitch or a toe
            that lost its wall can wind up.
    """

    def __init__(self, gain: float, limit: float) -> None:
        self.gain = float(gain)
        self.limit = float(limit)
        self.correction = np.zeros((N_LEGS, 3))
        """The correction each toe's next command gets, (6, 3) [N, world frame]."""

    def reset(self) -> None:
        """Forget every correction (a new episode)."""
        self.correction = np.zeros((N_LEGS, 3))

    def update(self, commanded: np.ndarray, measured: np.ndarray, held: np.ndarray) -> None:
        """Integrate one step: ``commanded`` (6, 3) [N] the forces the step asked for (without the
        correction), ``measured`` (6, 3) [N] those the walls exerted, ``held`` (6,) bool the toes that
        stood on the wall through the step. Every other toe's correction returns to zero."""
        if self.gain == 0.0:
            return
        correction = np.where(held[:, None], self.correction + self.gain * (commanded - measured), 0.0)
        norms = np.linalg.norm(correction, axis=1)
        too_large = norms > self.limit
        if too_large.any():
            correction[too_large] *= (self.limit / norms[too_large])[:, None]
        self.correction = correction

    @property
    def active_correction(self) -> np.ndarray | None:
        """:attr:`correction`, or None when tracking is off (nothing to add)."""
        return self.correction if self.gain != 0.0 else None
