"""The whole-body stiffness model (eq. 3-6): toe forces from wall deflections, and back.

With ``G_i = [I; P_i]`` (6 x 3) and ``P_i = skew(p_i)`` for toe i relative to the COM,
``A = sum_i G_i K_i G_i^T`` (eq. 4) and the toe reaction force is (eq. 6)::

    f_i = K_i (delta_wall_i - G_i^T delta_com),   G_i^T delta_com = d + theta x p_i

so eq. 3 reads ``sum_i G_i f_i = -[F_tot; M_tot]``: the wall forces balance the load.

Gauge freedom (DESIGN §4): adding one rigid motion to delta_com and to every delta_wall changes
no force (rank 18 of 24). :func:`wall_deflections` therefore takes delta_com as the reference
(zero by default: commands relative to the loaded body) and returns the delta_wall that realise
the given forces; :func:`toe_forces` solves eq. 3 for delta_com and applies eq. 6.
"""

from __future__ import annotations

import numpy as np

from planner.errors import InvalidInputError
from planner.robot import skew


def wrench_maps(toes_from_com: np.ndarray) -> np.ndarray:
    """``G_i = [I; P_i]`` for each toe, shape (n, 6, 3): ``G_i @ f_i`` is f_i's wrench about the COM."""
    p = np.asarray(toes_from_com, dtype=float)
    maps = np.zeros((len(p), 6, 3))
    maps[:, :3, :] = np.eye(3)
    maps[:, 3:, :] = np.array([skew(row) for row in p])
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


def wall_deflections(stiffnesses: np.ndarray, toes_from_com: np.ndarray, forces: np.ndarray,
                     delta_com: np.ndarray | None = None) -> np.ndarray:
    """The delta_wall (n, 3) [m] that realise ``forces`` (n, 3) [N] (eq. 6 inverted).

    ``delta_wall_i = K_i^-1 f_i + G_i^T delta_com`` with delta_com (6,) the gauge reference
    (zero: deflections measured from the loaded body). The forces must balance the load for
    :func:`toe_forces` to give them back.
    """
    forces = np.asarray(forces, dtype=float)
    delta_com = np.zeros(6) if delta_com is None else np.asarray(delta_com, dtype=float)
    g = wrench_maps(toes_from_com)
    return np.linalg.solve(stiffnesses, forces[..., None])[..., 0] + np.einsum("nji,j->ni", g, delta_com)


def joint_targets(joint_angles: np.ndarray, jacobians: np.ndarray, joint_stiffness, forces: np.ndarray
                  ) -> np.ndarray:
    """Servo set-points that make P-controlled joints exert ``forces`` at the toes, (n, 3) [rad].

    With servo torque ``k (q_target - q)`` balancing the wall's force (``tau = J^T f``), the
    set-point is ``q - k^-1 J^T f``: the same delta_wall as :func:`wall_deflections` with
    delta_com = 0, mapped to the joints through ``J^-1`` (``J^-1 K^-1 = k^-1 J^T``).
    """
    gains = np.asarray(joint_stiffness, dtype=float)
    torques = np.einsum("nji,nj->ni", jacobians, forces)
    return np.asarray(joint_angles, dtype=float) - torques / gains
