"""The servos' stiffness identified online from the torques they report: what
``EnvSettings(estimate_servo_gains=True)`` computes the set-points through.

A position servo with P gain ``k`` and D gain ``d`` exerts ``tau = k (q_des - q) - d qdot``; it
reports ``tau`` (its load, from the motor current), ``q`` and ``qdot``, and the controller knows
``q_des``. With ``e = q_des - q`` and the modelled gains ``k0``, the least-squares factor ``s`` of
``tau + d qdot = s k0 e`` over the joints is

    s = sum_j k0_j e_j (tau_j + d_j qdot_j) / sum_j (k0_j e_j)^2

the servos' stiffness as a multiple of the modelled one (one factor for all joints: a batch of
servos softer or stiffer than their datasheet). Joints at their torque limit (the law is clipped
there) and joints barely deflected (their ratio is noise) are left out; a first-order low-pass
over ``time_constant`` seconds steadies the factor, which starts at 1 (the model) each episode.

The set-points ``q - k^-1 (J^T f + tau_g)`` through the modelled ``k`` realise ``s`` times the
commanded torque on servos ``s`` times as stiff: on servos softer than modelled the body sinks
below its plan (every failing obstacle draw of the robustness study had servos at 0.82-0.93 of
nominal). In simulation the reported torque is the PD law exactly (the state it was computed
from is one substep older than the one read), so the factor converges to the drawn one; a real
servo's load reading is noisier, which the low-pass is for.
"""

from __future__ import annotations

import math

import numpy as np

from climb_env.errors import InvalidValueError

MIN_DEFLECTION = 0.01
"""Joints deflected less than this from their set-point [rad] are left out of the fit."""
SATURATION = 0.98
"""Joints exerting at least this fraction of ``tau_max`` are left out (the law is clipped there)."""
SCALE_RANGE = (0.25, 4.0)
"""The factor is kept within this range: a fit outside it is a broken measurement, not a servo."""


class ServoGainEstimator:
    """A low-passed estimate of the servos' stiffness as a factor on the modelled gains.

    Args:
        stiffness: the modelled P gains ``k0`` [N m/rad], (3,) per joint kind or (6, 3).
        damping: the servos' D gain ``d`` [N m s/rad] (known: a servo's own damping).
        tau_max: the servos' torque limit [N m].
        dt: the time between two updates (the control step) [s].
        time_constant: the low-pass's time constant [s].
    """

    def __init__(self, stiffness, damping: float, tau_max: float, dt: float, time_constant: float) -> None:
        if not (math.isfinite(damping) and damping >= 0):
            raise InvalidValueError("damping", damping, "be non-negative")
        for name, value in (("tau_max", tau_max), ("dt", dt), ("time_constant", time_constant)):
            if not (math.isfinite(value) and value > 0):
                raise InvalidValueError(name, value, "be positive")
        stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), (6, 3))
        if not (np.all(np.isfinite(stiffness)) and np.all(stiffness > 0)):
            raise InvalidValueError("stiffness", stiffness, "be positive gains [N m/rad]")
        self.stiffness = stiffness.copy()
        self.damping = float(damping)
        self.tau_max = float(tau_max)
        self.blend = 1.0 - math.exp(-dt / time_constant)
        """The weight of each new fit in the estimate (the low-pass discretised exactly)."""
        self.scale = 1.0
        """The current estimate: the servos' stiffness over the modelled one."""

    def reset(self) -> None:
        """Start an episode from the model (a factor of 1)."""
        self.scale = 1.0

    @property
    def gains(self) -> np.ndarray:
        """The estimated P gains, (6, 3) [N m/rad]."""
        return self.scale * self.stiffness

    def update(self, torques: np.ndarray, targets: np.ndarray, angles: np.ndarray,
               velocities: np.ndarray) -> None:
        """One control step's measurement, each (6, 3): the torques the servos report [N m], their
        set-points, angles [rad] and velocities [rad/s]. A step without a usable joint, or with a
        non-finite value, leaves the estimate as it is."""
        if not all(np.all(np.isfinite(x)) for x in (torques, targets, angles, velocities)):
            return   # a broken reading (the episode is ending anyway)
        model = self.stiffness * (targets - angles)          # k0 e
        used = (np.abs(torques) < SATURATION * self.tau_max) & (np.abs(targets - angles) >= MIN_DEFLECTION)
        denominator = float(np.sum(model[used] ** 2))
        if denominator <= 0.0:
            return
        fit = float(np.sum(model[used] * (torques[used] + self.damping * velocities[used]))) / denominator
        low, high = SCALE_RANGE
        self.scale += self.blend * (min(max(fit, low), high) - self.scale)
