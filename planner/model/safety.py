"""The safety factors of a stance under given contact forces (eq. 7-8).

Over the stance toes, ``mu_c = max ||f_t|| / f_n`` and ``tau_c = max |tau|`` with ``tau_i = J_i^T f_i``
(the joint torque the wall's force produces; the motors apply ``-tau_i``, and the limits are
symmetric so the sign does not matter); ``S_mu = mu / mu_c`` (the smallest ratio over the toes
when mu differs per toe) and ``S_tau = tau_max / tau_c``.

The per-toe quantities are :func:`critical_friction` and :func:`friction_margin`; every place
that needs them, planned (the force problems) or measured (the environment, the studies), calls
these two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.errors import InvalidInputError
from planner.legs import N_LEGS
from planner.model.robot import Hexapod
from planner.model.stance import Stance
from planner.model.stiffness import joint_torques


def critical_friction(normal: float, tangential: float) -> float:
    """``mu_c = ||f_t|| / f_n`` of one toe (eq. 7): the least friction coefficient that holds it,
    from its normal force and the magnitude of its tangential force [N]; ``inf`` when the toe is
    not pushed into the wall (f_n <= 0: it holds nothing)."""
    return tangential / normal if normal > 0 else math.inf


def friction_margin(mu: float, normal: float, tangential: float) -> float:
    """``S_mu = mu / mu_c`` of one toe (eq. 7), written ``mu f_n / ||f_t||``: ``inf`` for a toe that
    needs no friction, ``0`` for one not pushed into the wall."""
    if normal <= 0:
        return 0.0
    return mu * normal / tangential if tangential > 0 else math.inf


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


def check_forces(forces) -> np.ndarray:
    """Validate a (6, 3) force array [N]."""
    forces = np.asarray(forces, dtype=float)
    if forces.shape != (N_LEGS, 3):
        raise InvalidInputError(f"forces must have shape (6, 3) [N], one row per leg, got {forces.shape}")
    if not np.isfinite(forces).all():  # the method: np.all's dispatch costs as much as the check
        raise InvalidInputError("forces contain NaN or inf")
    return forces


def safety_factors(hexapod: Hexapod, stance: Stance, forces) -> SafetyFactors:
    """mu_c, tau_c, S_mu and S_tau of ``forces`` (6, 3) [N, world frame, wall on toe] at ``stance``."""
    forces = check_forces(forces)
    legs = stance.legs
    local = np.einsum("nij,nj->ni", stance.frames[legs], forces[legs])
    jacobians = hexapod.jacobians(stance.joint_angles, stance.rotation_body_to_world)[legs]
    return factors_of(legs, local, joint_torques(jacobians, forces[legs]), stance.mu[legs],
                      hexapod.params.tau_max)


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
        mu_c_per_leg[leg] = critical_friction(f_n, tangential)
        tau_c_per_leg[leg] = max(abs(tau[0]), abs(tau[1]), abs(tau[2]))
        s_mu = min(s_mu, friction_margin(mu_leg, f_n, tangential))
    tau_c = max(tau_c_per_leg)
    full_torques = np.zeros((N_LEGS, 3))
    full_torques[legs] = torques
    s_tau = tau_max / tau_c if tau_c > 0 else math.inf
    return SafetyFactors(max(mu_c_per_leg), tau_c, s_mu, s_tau, np.array(mu_c_per_leg),
                         np.array(tau_c_per_leg), full_torques)
