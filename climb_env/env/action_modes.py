"""What an action of ``TwoWallClimb-v0`` means: its ``action_mode``.

* ``"forces"`` (18 entries): the contact forces themselves (:class:`~climb_env.env.ActionMapping`).
* ``"residual"`` (18 entries): a correction to the expert's forces at the measured stance, entry by
  entry in the contact frames (leg-major: normal, t1, t2), ``residual_scale`` newtons per unit.
  The zero action is the expert.
* ``"internal"`` (12 entries): coordinates of the null space of the equilibrium at the measured
  stance, ``internal_scale`` newtons per unit, added to the least-norm forces that carry the load
  (the robot's weight, payload and planned acceleration as the expert knows them). Every action
  balances that load exactly: it only chooses the internal (squeeze) forces. Six legs in stance
  have 12 such coordinates, five legs 9 (entries 9-11 are then ignored).

In the residual and internal modes the resulting forces are bounded to the action's force box
(``normal_force_range``, ``tangent_force_max``) rather than the action to [-1, 1]: the safety
filter's nearest safe forces are then always expressible as an action, and an action a policy
keeps within [-1, 1] stays within it anyway.

The internal basis follows the stance continuously: each instant's basis of the plan's null
space is projected onto the measured stance's null space and orthonormalised (the nearest
orthonormal basis, a polar factor), so a coordinate means the same squeeze from one control
step to the next, where a fresh SVD could flip or rotate it.
"""

from __future__ import annotations

import numpy as np

from planner import N_LEGS, ClimbPlan, StanceMatrices, contact_frames, equilibrium_matrix

ACTION_MODES = ("forces", "residual", "internal")
INTERNAL_SIZE = 3 * N_LEGS - 6
"""Null-space coordinates of a six-leg stance: 18 force components less the 6 of the wrench."""


def action_size(mode: str) -> int:
    """Entries of an action in ``mode``."""
    return INTERNAL_SIZE if mode == "internal" else 3 * N_LEGS


def bounded(local: np.ndarray, normal_range: tuple[float, float], tangent_max: float) -> np.ndarray:
    """Local forces (n, 3) (normal, t1, t2) [N] within the action's force box."""
    out = np.empty_like(local)
    out[:, 0] = np.clip(local[:, 0], *normal_range)
    out[:, 1:] = np.clip(local[:, 1:], -tangent_max, tangent_max)
    return out


def null_space(equilibrium: np.ndarray) -> np.ndarray:
    """An orthonormal basis (3n, 3n - 6) of the forces that exert no wrench: ``equilibrium`` (6, 3n)."""
    _, _, vt = np.linalg.svd(equilibrium)
    return vt[6:].T


class InternalForces:
    """The internal mode's map for one executed plan: null-space coordinates <-> local forces.

    Args:
        plan: the executed plan; its toes, body and normals at each instant give that instant's
            reference basis.
    """

    def __init__(self, plan: ClimbPlan) -> None:
        self.plan = plan
        """The plan whose instants give the reference bases."""
        self._reference: dict[tuple[int, bytes], np.ndarray] = {}

    def reference(self, instant: int, legs: np.ndarray) -> np.ndarray:
        """The basis of the plan's null space at ``instant`` for the stance ``legs``, (3n, 3n - 6)."""
        key = (instant, np.asarray(legs).tobytes())
        if key not in self._reference:
            plan = self.plan
            frames = contact_frames(plan.normals[instant][legs])
            equilibrium = equilibrium_matrix(plan.instant_toes[instant][legs], plan.instant_com[instant],
                                             frames)
            self._reference[key] = null_space(equilibrium)
        return self._reference[key]

    def basis(self, matrices: StanceMatrices, instant: int) -> tuple[np.ndarray, np.ndarray]:
        """The least-norm local forces carrying the load (3n,) [N] and the measured stance's
        null-space basis (3n, 3n - 6) nearest the instant's reference."""
        e = matrices.equilibrium
        pinv = np.linalg.pinv(e)
        particular = pinv @ (-matrices.load)
        reference = self.reference(instant, matrices.legs)
        projected = reference - pinv @ (e @ reference)
        u, _, vt = np.linalg.svd(projected, full_matrices=False)
        return particular, u @ vt

    def to_local(self, coordinates: np.ndarray, matrices: StanceMatrices, instant: int,
                 scale: float) -> np.ndarray:
        """Local forces (n, 3) [N] of the null-space ``coordinates`` (at least 3n - 6 entries)."""
        particular, basis = self.basis(matrices, instant)
        k = basis.shape[1]
        return (particular + basis @ (scale * np.asarray(coordinates[:k], dtype=float))).reshape(-1, 3)

    def to_coordinates(self, local: np.ndarray, matrices: StanceMatrices, instant: int,
                       scale: float) -> np.ndarray:
        """The coordinates (INTERNAL_SIZE,) of local forces (n, 3): their internal part, exact when
        they carry the load (zeros beyond 3n - 6)."""
        particular, basis = self.basis(matrices, instant)
        out = np.zeros(INTERNAL_SIZE)
        out[:basis.shape[1]] = basis.T @ (np.asarray(local, dtype=float).ravel() - particular) / scale
        return out
