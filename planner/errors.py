"""The planner's exception hierarchy: misuse raises a subclass of :class:`PlannerError`.

Results of a solve (infeasible, not found) are values, never exceptions (see
:mod:`planner.status`); these errors are for input a caller must change (bad shapes, NaN,
mu <= 0, an unreachable toe, a missing solver). Each carries the fields a caller needs to react
without parsing the message.
"""

from __future__ import annotations

import numpy as np

from planner.legs import LEG_NAMES


class PlannerError(Exception):
    """Root of every error the planner raises."""


class InvalidInputError(PlannerError, ValueError):
    """An input has the wrong shape, a NaN, or a value outside its domain."""


class UnreachableError(PlannerError, ValueError):
    """A toe target lies outside the leg's reach or joint limits.

    Attributes:
        leg: index of the leg, 0..5 in the order ``LF, LM, LB, RF, RM, RB``.
        target: the toe target relative to the body origin, body frame, (3,) [m].
        reason: why it cannot be reached, and what to change.
    """

    def __init__(self, leg: int, target, reason: str) -> None:
        self.leg = int(leg)
        self.target = np.array(target, dtype=float)
        self.reason = reason
        super().__init__(f"leg {LEG_NAMES[self.leg]}: toe target {np.round(self.target, 4).tolist()} m "
                         f"{reason}")

    def __reduce__(self):  # pickled across processes with its fields, not its message
        return type(self), (self.leg, self.target, self.reason)


class SolverUnavailableError(PlannerError, RuntimeError):
    """The requested solver is not installed or not licensed."""


def checked_array(value, shape: tuple[int, ...], name: str, copy: bool = False) -> np.ndarray:
    """``value`` as a float array of ``shape`` (-1: any size), or :class:`InvalidInputError` saying
    what is wrong with ``name`` (its shape, or a NaN/inf). ``copy`` never aliases the caller's array."""
    array = np.array(value, dtype=float) if copy else np.asarray(value, dtype=float)
    if array.ndim != len(shape) or any(s not in (-1, a) for s, a in zip(shape, array.shape)):
        raise InvalidInputError(f"{name} must have shape {shape} (-1: any), got {array.shape}")
    if not np.isfinite(array).all():  # the method: np.all's dispatch costs twice the check here
        raise InvalidInputError(f"{name} contains NaN or inf: {array.tolist()}")
    return array
