"""Body rotations: the exact roll-pitch-yaw matrix, the paper's linearisation (eq. 9), the
cross-product matrix (the P_i of eq. 5) and a rotation's rotation vector.

``rpy = (alpha, beta, gamma)`` are roll, pitch and yaw [rad] and ``R = Rz(yaw) Ry(pitch) Rx(roll)``
maps body vectors to the world.
"""

from __future__ import annotations

import math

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


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) [rad] (axis times angle, the angle in [0, pi]) of a rotation matrix
    (3, 3): what ``scipy.spatial.transform.Rotation.from_matrix(rotation).as_rotvec()`` computes
    (its quaternion by Markley's method, then its angle; with scipy 1.17 the same numbers to the
    last bit on 320,000 random rotations), without that call's checks and array dispatch: ~6 us
    instead of ~220 us, and the environment takes one every control step.

    ``rotation`` must be a rotation (orthonormal, det +1; a product of rotations is one to
    rounding): scipy would first replace a matrix that is not by the nearest rotation.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(rotation, dtype=float).tolist()
    trace = m00 + m11 + m22
    if trace > max(m00, m11, m22):   # the first largest of the diagonal and the trace decides
        q = [m21 - m12, m02 - m20, m10 - m01, 1.0 + trace]
    else:
        m = ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22))
        i = 0 if m00 >= m11 and m00 >= m22 else (1 if m11 >= m22 else 2)
        j, k = (i + 1) % 3, (i + 2) % 3
        q = [0.0] * 4
        q[i] = 1.0 - trace + 2.0 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    x, y, z, w = (v / norm for v in q)
    if w < 0:   # the quaternion with w >= 0: the angle in [0, pi]
        x, y, z, w = -x, -y, -z, -w
    angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:   # angle / sin(angle / 2) by its series
        square = angle * angle
        scale = 2.0 + square / 12.0 + 7.0 * square * square / 2880.0
    else:
        scale = angle / math.sin(angle / 2.0)
    return np.array([scale * x, scale * y, scale * z])
