"""Body rotations: the exact roll-pitch-yaw matrix, the paper's linearisation (eq. 9), and the
cross-product matrix (the P_i of eq. 5).

``rpy = (alpha, beta, gamma)`` are roll, pitch and yaw [rad] and ``R = Rz(yaw) Ry(pitch) Rx(roll)``
maps body vectors to the world.
"""

from __future__ import annotations

import numpy as np

from planner.errors import checked_array


def rotation_entries(roll, pitch, yaw, cos=np.cos, sin=np.sin) -> list[list]:
    """The nine entries of ``R = Rz Ry Rx``, row by row, with the given ``cos`` and ``sin``: numbers
    with numpy's, symbols with a modelling tool's (the NLP's CasADi), so one formula serves both."""
    cr, sr, cp, sp = cos(roll), sin(roll), cos(pitch), sin(pitch)
    cy, sy = cos(yaw), sin(yaw)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def rotation_matrix(rpy) -> np.ndarray:
    """Exact rotation body->world for roll, pitch, yaw ``(alpha, beta, gamma)`` [rad], (3, 3)."""
    roll, pitch, yaw = checked_array(rpy, (3,), "rpy")
    return np.array(rotation_entries(roll, pitch, yaw))


def rpy_from_rotation(rotation) -> np.ndarray:
    """Roll, pitch, yaw (3,) [rad] of a rotation body->world (3, 3): the inverse of
    :func:`rotation_matrix` for pitch within (-90, 90) deg."""
    r = checked_array(rotation, (3, 3), "rotation")
    return np.array([np.arctan2(r[2, 1], r[2, 2]), -np.arcsin(np.clip(r[2, 0], -1.0, 1.0)),
                     np.arctan2(r[1, 0], r[0, 0])])


def linearized_rotation(rpy) -> np.ndarray:
    """The paper's small-angle rotation (eq. 9): ``I + [Theta]_x`` for ``Theta = (alpha, beta, gamma)``."""
    roll, pitch, yaw = checked_array(rpy, (3,), "rpy")
    return np.array([[1.0, -yaw, pitch], [yaw, 1.0, -roll], [-pitch, roll, 1.0]])


def linearized_rotation_rows(v) -> np.ndarray:
    """``B`` (3, 3) with ``linearized_rotation(Theta) @ v == v + B @ Theta`` (eq. 9 applied to a
    body vector ``v`` (3,)): how the MICP writes a rotated body point linearly in ``Theta``."""
    return -skew(v)


def skew(v) -> np.ndarray:
    """Cross-product matrix: ``skew(v) @ u == np.cross(v, u)``; the paper's P_i (eq. 5) is skew(p_i)."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
