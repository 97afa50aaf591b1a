"""The planner's exception hierarchy: misuse raises a subclass of :class:`PlannerError`.

Results of a solve (infeasible, not found) are values, never exceptions; these errors are for
input a caller must change (bad shapes, NaN, mu <= 0, an unreachable toe, a missing solver).
"""

from __future__ import annotations


class PlannerError(Exception):
    """Root of every error the planner raises."""


class InvalidInputError(PlannerError, ValueError):
    """An input has the wrong shape, a NaN, or a value outside its domain."""


class UnreachableError(PlannerError, ValueError):
    """A toe target lies outside the leg's reach or joint limits."""


class SolverUnavailableError(PlannerError, RuntimeError):
    """The requested solver is not installed or not licensed."""


def checked_array(value, shape: tuple[int, ...], name: str, copy: bool = False):
    """``value`` as a float array of ``shape`` (-1: any size), or :class:`InvalidInputError` saying
    what is wrong with ``name`` (its shape, or a NaN/inf). ``copy`` never aliases the caller's array."""
    import numpy as np

    array = np.array(value, dtype=float) if copy else np.asarray(value, dtype=float)
    if array.ndim != len(shape) or any(s not in (-1, a) for s, a in zip(shape, array.shape)):
        raise InvalidInputError(f"{name} must have shape {shape} (-1: any), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} contains NaN or inf: {array.tolist()}")
    return array
