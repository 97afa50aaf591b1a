"""Safety factors of a stance under given contact forces (eq. 7-8).

Over the stance toes, ``mu_c = max ||f_t|| / f_n`` and ``tau_c = max |tau|`` with ``tau_i = J_i^T f_i``
(the joint torque the wall's force produces; the motors apply ``-tau_i``, and the limits are
symmetric so the sign does not matter); ``S_mu = mu / mu_c`` (the smallest ratio over the toes
when mu differs per toe) and ``S_tau = tau_max / tau_c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.errors import InvalidInputError
from planner.robot import N_LEGS, Hexapod
from planner.stance import Stance


@dataclass(frozen=True, eq=False)
class SafetyFactors:
    """Safety factors of one instant.

    Attributes:
        mu_c: critical friction coefficient, the largest ||f_t|| / f_n over stance toes.
        tau_c: critical torque, the largest |tau| over the stance legs' joints [N m].
        s_mu: friction safety factor mu / mu_c (inf when no toe needs friction).
        s_tau: torque safety factor tau_max / tau_c (inf with zero torques).
        mu_c_per_leg: ||f_t|| / f_n per leg, (6,), 0 for a lifted leg.
        tau_c_per_leg: largest |tau| of each leg's three joints, (6,) [N m], 0 for a lifted leg.
        torques: joint torques tau_i = J_i^T f_i, (6, 3) [N m], 0 for a lifted leg.
    """

    mu_c: float
    tau_c: float
    s_mu: float
    s_tau: float
    mu_c_per_leg: np.ndarray
    tau_c_per_leg: np.ndarray
    torques: np.ndarray


def joint_torques(hexapod: Hexapod, stance: Stance, forces: np.ndarray) -> np.ndarray:
    """tau_i = J_i^T f_i for every stance leg, (6, 3) [N m]; zero rows for lifted legs."""
    jac = hexapod.jacobians(stance.joint_angles, stance.rotation_body_to_world)
    torques = np.einsum("nji,nj->ni", jac, forces)
    torques[~stance.in_stance] = 0.0
    return torques


def check_forces(forces) -> np.ndarray:
    """Validate a (6, 3) force array [N]."""
    forces = np.asarray(forces, dtype=float)
    if forces.shape != (N_LEGS, 3):
        raise InvalidInputError(f"forces must have shape (6, 3) [N], one row per leg, got {forces.shape}")
    if not np.all(np.isfinite(forces)):
        raise InvalidInputError("forces contain NaN or inf")
    return forces


def safety_factors(hexapod: Hexapod, stance: Stance, forces) -> SafetyFactors:
    """mu_c, tau_c, S_mu and S_tau of ``forces`` (6, 3) [N, world frame, wall on toe] at ``stance``."""
    forces = check_forces(forces)
    legs = stance.legs
    local = np.einsum("nij,nj->ni", stance.frames[legs], forces[legs])
    torques = joint_torques(hexapod, stance, forces)[legs]
    return factors_of(legs, local, torques, stance.mu[legs], hexapod.params.tau_max)


def factors_of(legs: np.ndarray, local: np.ndarray, torques: np.ndarray, mu: np.ndarray,
               tau_max: float) -> SafetyFactors:
    """Safety factors from the stance legs' local forces (n, 3) [N] and torques (n, 3) [N m]."""
    normal = local[:, 0]
    tangential = np.hypot(local[:, 1], local[:, 2])
    pushed = normal > 0
    # A stance toe that is not pushed into the wall holds nothing: it has no friction margin.
    ratio = np.divide(tangential, normal, out=np.full(len(normal), np.inf), where=pushed)
    mu_c_per_leg = np.zeros(N_LEGS)
    mu_c_per_leg[legs] = ratio
    tau_c_per_leg = np.zeros(N_LEGS)
    tau_c_per_leg[legs] = np.abs(torques).max(axis=1)
    full_torques = np.zeros((N_LEGS, 3))
    full_torques[legs] = torques
    mu_c = float(ratio.max())
    tau_c = float(tau_c_per_leg.max())
    with np.errstate(divide="ignore"):
        s_mu = float((mu / ratio).min())  # mu / 0 = inf: a toe needing no friction has no limit
    s_tau = float(tau_max / tau_c) if tau_c > 0 else float("inf")
    return SafetyFactors(mu_c, tau_c, s_mu, s_tau, mu_c_per_leg, tau_c_per_leg, full_torques)
