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
