"""Safety factors of a stance under given contact forces (eq. 7-8).

Over the stance toes, ``mu_c = max ||f_t|| / f_n`` and ``tau_c = max |tau|`` with ``tau_i = J_i^T f_i``
(the joint torque the wall's force produces; the motors apply ``-tau_i``, and the limits are
symmetric so the sign does not matter); ``S_mu = mu / mu_c`` (the smallest ratio over the toes
when mu differs per toe) and ``S_tau = tau_max / tau_c``.
"""

from __future__ import annotations

import math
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
    # Plain Python over at most six legs: cheaper than numpy's per-call cost at this size, and
    # this runs after every force-planner and safety-filter solve.
    mu_c_per_leg, tau_c_per_leg = [0.0] * N_LEGS, [0.0] * N_LEGS
    s_mu = math.inf
    for leg, (f_n, f_t1, f_t2), tau, mu_leg in zip(legs.tolist(), local.tolist(), torques.tolist(),
                                                   mu.tolist()):
        tangential = math.hypot(f_t1, f_t2)
        # A stance toe that is not pushed into the wall holds nothing: it has no friction margin.
        ratio = tangential / f_n if f_n > 0 else math.inf
        mu_c_per_leg[leg] = ratio
        tau_c_per_leg[leg] = max(abs(tau[0]), abs(tau[1]), abs(tau[2]))
        if ratio > 0:
            s_mu = min(s_mu, mu_leg / ratio)
    tau_c = max(tau_c_per_leg)
    full_torques = np.zeros((N_LEGS, 3))
    full_torques[legs] = torques
    s_tau = tau_max / tau_c if tau_c > 0 else math.inf
    return SafetyFactors(max(mu_c_per_leg), tau_c, s_mu, s_tau, np.array(mu_c_per_leg),
                         np.array(tau_c_per_leg), full_torques)
