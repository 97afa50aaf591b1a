"""The one status vocabulary of every planner result.

A result is a value, never an exception: it says whether it found something (``found``), its
:class:`Status`, and, when it did not, a ``reason`` in words. The same words serve the force
problems (one instant), the posture planner (the postures of a climb) and a whole climb
(:class:`~planner.climb.ClimbPlan`), and the feasibility study labels its grid points with the
climb's three.
"""

from __future__ import annotations

from enum import Enum


class Status(str, Enum):
    """What a solve or a plan came to. A ``str`` subclass: it compares equal to its value and is
    written to JSON as it, e.g. ``Status.OPTIMAL == "optimal"``."""

    OPTIMAL = "optimal"
    """Found and proven optimal (for the NLP: a local optimum)."""
    FEASIBLE = "feasible"
    """Found, but optimality not proven within the solver's limits."""
    INFEASIBLE = "infeasible"
    """Proven to have no solution."""
    TIME_LIMIT = "time_limit"
    """Stopped at the time limit without a solution."""
    SOLVER_ERROR = "solver_error"
    """The solver stopped for another reason (numerical trouble, iteration limit)."""
    NO_CONTACT = "no_contact"
    """Checked before solving: a leg has no contact region within its reach."""
    UNREACHABLE_GOAL = "unreachable_goal"
    """Checked before solving: the goal is farther than the rounds' step bounds reach."""
    SUCCESS = "success"
    """A whole climb: postures, and forces at every gait instant."""
    KINEMATIC_FAILURE = "kinematic_failure"
    """A whole climb: no postures, or a toe out of reach at an instant."""
    FORCE_FAILURE = "force_failure"
    """A whole climb: postures, but no safe forces at some instant."""

    def __str__(self) -> str:
        return self.value

    @property
    def label(self) -> str:
        """The status in words for tables and plots (``"force failure"``)."""
        return self.value.replace("_", " ")
