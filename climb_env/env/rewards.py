"""Reward terms, cost and termination of one step of ``TwoWallClimb-v0``, as pure functions of what
the step measured (the weights and thresholds are :class:`~climb_env.env.EnvSettings` fields).

Per-toe quantities come as plain Python lists of six values in leg order: on six toes numpy's
per-call cost is larger than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from planner import friction_margin

# --- what the step measured ---------------------------------------------------------------------


def loaded_legs(in_stance: Sequence[bool], normal: Sequence[float], slip_load: float) -> list[bool]:
    """Which of the legs ``in_stance`` press with a normal force (``normal`` [N]) of at least
    ``slip_load`` [N]: the toes whose slip and friction use are measured."""
    return [used and n >= slip_load for used, n in zip(in_stance, normal)]


def measured_safety_factors(legs: Sequence[bool], mu: Sequence[float], normal: Sequence[float],
                            tangential: Sequence[float], peak_torque: float,
                            tau_max: float) -> tuple[float, float]:
    """Measured S_mu, eq. 7 (:func:`planner.friction_margin`) over the toes ``legs`` (0 when there is
    none), and S_tau,
    ``tau_max / peak_torque`` over every servo (the torques actually applied); both capped at 1e3.

    ``normal`` and ``tangential`` are the magnitudes of each toe's normal and friction force [N],
    ``peak_torque`` the largest |torque| of the step [N m]."""
    ratios = [friction_margin(m, n, t) for used, m, n, t in zip(legs, mu, normal, tangential) if used]
    s_mu = min(min(ratios), 1e3) if ratios else 0.0
    s_tau = min(tau_max / peak_torque, 1e3) if peak_torque > 0 else 1e3
    return s_mu, s_tau


def tilt_angle(rotation_planned: np.ndarray, rotation: np.ndarray) -> float:
    """The angle of ``R_planned^T R`` [rad]: how far the body is tilted from its planned
    orientation (both (3, 3), body to world)."""
    # trace(R_planned^T R) is the sum of the elementwise product.
    trace = float(np.vdot(rotation_planned, rotation))
    return math.acos(min(max((trace - 1) / 2, -1.0), 1.0))


class ComPath:
    """The plan's COM path (posture to posture, one segment per round) and how far along it a body
    position is.

    Args:
        com: the plan's body positions, posture by posture, (M + 1, 3) [m].
    """

    def __init__(self, com: np.ndarray) -> None:
        path = np.diff(com, axis=0)
        self._start, self._segments = com[:-1], path
        self._lengths = np.linalg.norm(path, axis=1)
        self._total = max(float(self._lengths.sum()), 1e-9)
        self._before = np.concatenate([[0.0], np.cumsum(self._lengths)[:-1]])

    def progress(self, position: np.ndarray, segment: int) -> float:
        """Fraction of the path's length up to ``position`` (3,) [m] projected onto segment
        ``segment`` (round r climbs segment r - 1), in [0, 1]."""
        j = segment
        direction, length = self._segments[j], self._lengths[j]
        along = 0.0 if length < 1e-9 else float(np.dot(position - self._start[j], direction)) / length**2
        along = min(max(along, 0.0), 1.0)
        return (self._before[j] + along * length) / self._total


# --- the reward terms (each in info) ------------------------------------------------------------


def progress_term(weight: float, progress: float, before: float) -> float:
    """``weight`` times the advance along the planned COM path, as a fraction of it."""
    return weight * (progress - before)


def slip_term(penalty: float, moved: Sequence[float]) -> float:
    """``-penalty`` [1/m] times the summed motion of the loaded stance toes in the step [m]."""
    return -penalty * sum(moved)


def torque_excess(peak_torques: np.ndarray, tau_max: float, soft_limit: float) -> float:
    """The sum over the servos of ``|tau| / tau_max`` above ``soft_limit``, from the step's peak
    torques (6, 3) [N m]."""
    return float(np.maximum(peak_torques / tau_max - soft_limit, 0.0).sum())


def torque_term(penalty: float, excess: float) -> float:
    """``-penalty`` times the :func:`torque_excess`."""
    return -penalty * excess


def effort_term(penalty: float, values: Sequence[float], in_stance: Sequence[bool]) -> float:
    """``-penalty`` times the squared action entries (18 ``values``) of the stance legs."""
    squares = [v * v for leg, used in enumerate(in_stance) if used for v in values[3 * leg:3 * leg + 3]]
    # numpy's pairwise sum: on 15-18 terms a plain sum() rounds differently.
    return -penalty * float(np.add.reduce(squares))


# --- cost and termination -------------------------------------------------------------------------


def step_cost(moved: Sequence[float], slip_cost: float, peak_torque: float, tau_max: float,
              s_mu: float) -> float:
    """1.0 on a safety violation, else 0.0: a loaded stance toe moved more than ``slip_cost`` [m] in
    the step, a servo reached its torque limit, or the measured S_mu is below 1."""
    at_limit = peak_torque >= tau_max * (1 - 1e-6)
    return 1.0 if (max(moved) > slip_cost or at_limit or s_mu < 1.0) else 0.0


def termination_reason(drop: float, tilt: float, slip: Sequence[float], max_drop: float,
                       max_tilt: float, max_slip: float) -> str:
    """Why the robot has failed ("" when it has not): the body ``drop`` [m] below its planned
    height beyond ``max_drop``, its ``tilt`` [rad] beyond ``max_tilt``, or a loaded stance toe's
    ``slip`` since it was loaded (six values [m]) beyond ``max_slip``."""
    slip_max = max(slip)
    if drop > max_drop:
        return f"fall: the body is {drop:.3f} m below its planned height"
    if tilt > max_tilt:
        return f"fall: the body is tilted {math.degrees(tilt):.1f} deg from plan"
    if slip_max > max_slip:
        leg = slip.index(slip_max)
        return f"slip: stance toe {leg} slid {slip[leg]:.3f} m"
    return ""
