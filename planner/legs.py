"""The legs: their order, names and walls, the same everywhere (see docs/ARCHITECTURE.md, Conventions).

Every array with one row per leg is in the order ``LF, LM, LB, RF, RM, RB``; the L legs brace on
the left wall (its face normal +x), the R legs on the right one (normal -x).
"""

from __future__ import annotations

LEG_NAMES: tuple[str, ...] = ("LF", "LM", "LB", "RF", "RM", "RB")
N_LEGS = 6
LEFT_LEGS = (0, 1, 2)
RIGHT_LEGS = (3, 4, 5)
MIRROR_LEG = (3, 4, 5, 0, 1, 2)
"""The leg at the mirrored place (x -> -x): LF <-> RF, LM <-> RM, LB <-> RB."""


def wall_of(leg: int) -> str:
    """The wall ``leg`` braces on: ``"left"`` or ``"right"``."""
    return "left" if leg in LEFT_LEGS else "right"
