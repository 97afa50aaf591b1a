"""The stiffness model (eq. 1-6): limb stiffness, the whole body's, and toe forces and deflections.

A leg with P-controlled joints of gains ``k`` (the servo stiffness) is a spring at its toe:
``K_i = (J_i k^-1 J_i^T)^-1`` (eq. 1). With ``G_i = [I; P_i]`` (6 x 3) and ``P_i = skew(p_i)``
for toe i relative to the COM (eq. 5), ``A = sum_i G_i K_i G_i^T`` (eq. 4) and the toe reaction
force is (eq. 6)::

    f_i = K_i (delta_wall_i - G_i^T delta_com),   G_i^T delta_com = d + theta x p_i

so eq. 3 reads ``sum_i G_i f_i = -[F_tot; M_tot]``: the wall forces balance the load.

Gauge freedom (docs/ARCHITECTURE.md, Choices the paper leaves open): adding one rigid motion to
delta_com and to every delta_wall changes no force (rank 18 of 24). :func:`wall_deflections`
therefore takes delta_com as the reference (zero by default: commands relative to the loaded
body) and returns the delta_wall that realise the given forces; :func:`toe_forces` solves eq. 3
for delta_com and applies eq. 6.

The robot realises a deflection through its servos: a P servo with set-point ``q_des`` exerts
``k (q_des - q)``, which balances the wall's force when ``q_des = q - k^-1 J^T f``
(:func:`joint_targets`); its toe then sits ``J k^-1 J^T f = K^-1 f`` behind where the wall holds
it, the delta_wall of eq. 6 with delta_com = 0.
"""

from __future__ import annotations

import numpy as np

from planner.errors import InvalidInputError
from planner.legs import LEG_NAMES


def limb_stiffness(jacobians: np.ndarray, joint_stiffness, legs=None) -> np.ndarray:
    """Cartesian stiffness of each limb at its toe, ``K = (J k^-1 J^T)^-1`` (eq. 1), (n, 3, 3) [N/m].

    Args:
        jacobians: the legs' Jacobians J_i, (n, 3, 3) [m/rad], in the frame K is wanted in.
        joint_stiffness: servo gains k of coxa, femur and tibia, (3,) [N m/rad].
        legs: the legs' indices (n,), for the error message.

    Raises :class:`InvalidInputError` at a singular posture (stretched or folded leg), where the
    limb has no finite stiffness matrix.
    """
    jac = np.asarray(jacobians, dtype=float)
    gains = np.asarray(joint_stiffness, dtype=float)
    compliance = (jac / gains) @ jac.transpose(0, 2, 1)
    singular = np.linalg.cond(compliance) > 1e10
    if np.any(singular):
        indices = np.asarray(list(legs if legs is not None else range(len(jac))))
        names = [LEG_NAMES[leg] for leg in indices[singular]]
        raise InvalidInputError(f"leg(s) {', '.join(names)} at a singular posture (stretched or folded): "
                                "the limb stiffness is undefined; bend the knee")
    return np.linalg.inv(compliance)


def wrench_maps(toes_from_com: np.ndarray) -> np.ndarray:
    """``G_i = [I; P_i]`` for each toe, shape (n, 6, 3): ``G_i @ f_i`` is f_i's wrench about the COM.

    ``P_i = skew(p_i)`` (eq. 5) written entry by entry for all toes at once: this runs in every
    force-planner and safety-filter call, where a loop over :func:`skew` costs more than the rest.
    """
    p = np.asarray(toes_from_com, dtype=float)
    maps = np.zeros((len(p), 6, 3))
    maps[:, 0, 0] = maps[:, 1, 1] = maps[:, 2, 2] = 1.0
    maps[:, 3, 1], maps[:, 3, 2] = -p[:, 2], p[:, 1]
    maps[:, 4, 0], maps[:, 4, 2] = p[:, 2], -p[:, 0]
    maps[:, 5, 0], maps[:, 5, 1] = -p[:, 1], p[:, 0]
    return maps


def whole_body_stiffness(stiffnesses: np.ndarray, toes_from_com: np.ndarray) -> np.ndarray:
    """The matrix A of eq. 4, shape (6, 6) [N/m, N, N m], for limb stiffnesses (n, 3, 3)."""
    g = wrench_maps(toes_from_com)
    return np.einsum("nij,njk,nlk->il", g, stiffnesses, g)


def toe_forces(stiffnesses: np.ndarray, toes_from_com: np.ndarray, delta_wall: np.ndarray,
               load: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forces the walls exert on the toes for given wall deflections (eq. 3 then eq. 6).

    Args:
        stiffnesses: limb stiffness matrices K_i, (n, 3, 3) [N/m].
        toes_from_com: toe positions relative to the COM, (n, 3) [m].
        delta_wall: wall-imposed deflection at each toe, (n, 3) [m].
        load: external wrench on the body about the COM [F_tot, M_tot], (6,) [N, N m].

    Returns:
        forces (n, 3) [N] and the COM deflection delta_com = [d, theta] (6,) [m, rad].
    """
    g = wrench_maps(toes_from_com)
    a = np.einsum("nij,njk,nlk->il", g, stiffnesses, g)
    rhs = np.asarray(load, dtype=float) + np.einsum("nij,njk,nk->i", g, stiffnesses, delta_wall)
    try:
        delta_com = np.linalg.solve(a, rhs)
    except np.linalg.LinAlgError as err:
        raise InvalidInputError("the stance toes are collinear: the whole-body stiffness A is "
                                "singular; put toes on both walls and spread them") from err
    rigid = np.einsum("nji,j->ni", g, delta_com)
    forces = np.einsum("nij,nj->ni", stiffnesses, delta_wall - rigid)
    return forces, delta_com


def joint_torques(jacobians: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """``tau_i = J_i^T f_i``, the joint torques a toe force ``f_i`` produces, (n, 3) [N m], for
    Jacobians (n, 3, 3) [m/rad] and forces (n, 3) [N] in the same frame."""
    return np.einsum("nji,nj->ni", jacobians, np.asarray(forces, dtype=float))


def servo_offsets(torques: np.ndarray, joint_stiffness) -> np.ndarray:
    """``k^-1 tau``: how far behind its set-point a P servo of gains ``k`` (3,) [N m/rad] sits while
    it exerts ``torques`` (n, 3) [N m], (n, 3) [rad]."""
    return torques * (1.0 / np.asarray(joint_stiffness, dtype=float))


def joint_targets(joint_angles: np.ndarray, torques: np.ndarray, joint_stiffness) -> np.ndarray:
    """Servo set-points ``q - k^-1 J^T f`` that make P servos exert the forces whose joint torques
    are ``torques`` (n, 3) [N m] (:func:`joint_torques`), at joint angles (n, 3) [rad]: (n, 3) [rad]."""
    return np.asarray(joint_angles, dtype=float) - servo_offsets(torques, joint_stiffness)


def wall_deflections(jacobians: np.ndarray, offsets: np.ndarray, toes_from_com: np.ndarray | None = None,
                     delta_com: np.ndarray | None = None) -> np.ndarray:
    """The delta_wall (n, 3) [m] that realise a force set (eq. 6 inverted).

    ``delta_wall_i = K_i^-1 f_i + G_i^T delta_com`` with ``K_i^-1 f_i = J_i k^-1 J_i^T f_i``, written
    from the servo offsets ``k^-1 J^T f`` (n, 3) [rad] (:func:`servo_offsets`) and the Jacobians
    (n, 3, 3); ``delta_com`` (6,) is the gauge reference (default zero: deflections measured from
    the loaded body; then ``toes_from_com`` (n, 3) [m] is not needed). The forces must balance the
    load for :func:`toe_forces` to give them back.
    """
    deflections = (np.asarray(jacobians, dtype=float) @ np.asarray(offsets, dtype=float)[:, :, None])[..., 0]
    if delta_com is None:
        return deflections
    g = wrench_maps(toes_from_com)
    return deflections + np.einsum("nji,j->ni", g, np.asarray(delta_com, dtype=float))
