"""The action of ``TwoWallClimb-v0``: contact forces in the toes' contact frames, scaled to [-1, 1].

Leg-major, 18 entries (leg i: entries 3i..3i+2, legs LF, LM, LB, RF, RM, RB), each the force the
wall should exert on the toe in its contact frame (normal, t1 horizontal, t2 up;
:func:`planner.contact_frames`). The normal entry a maps linearly onto ``normal_force_range``
(a = -1: the least, a = 1: the most), each tangential entry onto ``a * tangent_force_max``.
"""

from __future__ import annotations

import math

import numpy as np

from climb_env.errors import InvalidActionError, InvalidValueError
from planner import N_LEGS

ACTION_SIZE = 3 * N_LEGS


class ActionMapping:
    """The affine map between actions and contact forces, shared by the environment and the safety
    filter (whose projection stays within the same force box).

    Args:
        normal_force_range: normal force an entry of -1 and +1 asks for, (low, high) [N].
        tangent_force_max: tangential force an entry of ±1 asks for, per tangent [N].

    The contact frames are the caller's: those of the footholds the action is applied at, (6, 3, 3).
    """

    def __init__(self, normal_force_range: tuple[float, float], tangent_force_max: float) -> None:
        low, high = normal_force_range
        self.normal_force_range = (low, high)
        self.tangent_force_max = tangent_force_max
        self.scale = np.tile([(high - low) / 2, tangent_force_max, tangent_force_max], N_LEGS)
        """Force per unit of action entry, (18,) [N]."""
        self.offset = np.tile([(high + low) / 2, 0.0, 0.0], N_LEGS)
        """Force at an action entry of 0, (18,) [N]."""
        self._affine = tuple(zip(self.scale.tolist(), self.offset.tolist()))  # plain floats

    def decode(self, action, size: int = ACTION_SIZE) -> list[float]:
        """The ``size`` entries of ``action`` as plain floats; :class:`~climb_env.errors.InvalidActionError`
        for a wrong shape or a NaN or inf entry."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (size,):
            what = ("contact forces of the six toes, leg-major" if size == ACTION_SIZE
                    else "the internal mode's null-space coordinates")
            raise InvalidActionError(f"action must have shape ({size},) ({what}), got {a.shape}", a.shape)
        values = a.tolist()
        if not math.isfinite(sum(values)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise InvalidActionError(f"action contains NaN or inf at entries {bad}; an action must be "
                                     "finite, in [-1, 1] (see climb_env.env for its layout)", a.shape, bad)
        return values

    def to_forces(self, values: list[float], frames: np.ndarray) -> np.ndarray:
        """The forces the 18 ``values`` (plain floats) ask for, each clipped to [-1, 1], in the
        contact ``frames`` (6, 3, 3): wall on toe, world frame, (6, 3) [N]."""
        # Clipped, scaled and offset as plain floats: numpy's per-call cost dominates on 18 values.
        local = [(-1.0 if v < -1.0 else (1.0 if v > 1.0 else v)) * scale + offset
                 for v, (scale, offset) in zip(values, self._affine)]
        return np.einsum("lij,li->lj", frames, np.array(local).reshape(N_LEGS, 3))

    def to_action(self, forces, frames: np.ndarray) -> np.ndarray:
        """The action asking for ``forces`` (6, 3) [N, wall on toe, world frame] in the contact
        ``frames`` (6, 3, 3), clipped to [-1, 1], (18,) float32."""
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (N_LEGS, 3):
            raise InvalidValueError("forces", forces.shape, "have shape (6, 3) (wall on toe, world frame)")
        local = np.einsum("lij,lj->li", frames, forces).reshape(ACTION_SIZE)
        return np.clip((local - self.offset) / self.scale, -1.0, 1.0).astype(np.float32)
