"""The environment's errors: the planner's :class:`~planner.InvalidInputError` with the offending
input as fields.

Misuse of the environment, the simulator, the gait or the safety filter (a bad shape, a NaN, a
setting outside its domain) raises the same error type as misuse of the planner, so one
``except planner.PlannerError`` (or ``ValueError``) catches both. Nothing here is raised during an
episode for what the robot does: a fall or a slip ends the episode, it is not an error.
"""

from __future__ import annotations

from typing import Any

from planner import InvalidInputError


class InvalidValueError(InvalidInputError):
    """An input outside its domain.

    Attributes:
        name: what the input is, e.g. ``"EnvSettings.mu"`` or ``"joint_targets"``.
        value: the value given (for an array, its shape or its entries).
        requirement: what it must be, e.g. ``"be positive [Hz]"``.
    """

    def __init__(self, name: str, value: Any, requirement: str, message: str | None = None) -> None:
        self.name, self.value, self.requirement = name, value, requirement
        shown = repr(value) if isinstance(value, str) else str(value)
        self.message = message if message is not None else f"{name} must {requirement}, got {shown}"
        super().__init__(self.message)

    def __reduce__(self):  # picklable across worker processes despite the keyword fields
        return type(self), (self.name, self.value, self.requirement, self.message)


class InvalidActionError(InvalidInputError):
    """An action the environment cannot apply.

    Attributes:
        shape: the action's shape.
        bad_entries: indices of its entries that are NaN or infinite (empty for a shape error).
    """

    def __init__(self, message: str, shape: tuple[int, ...], bad_entries: tuple[int, ...] = ()) -> None:
        self.message, self.shape, self.bad_entries = message, tuple(shape), tuple(bad_entries)
        super().__init__(message)

    def __reduce__(self):
        return type(self), (self.message, self.shape, self.bad_entries)
