"""The slip bookkeeping of the stance toes: where each toe was loaded, and how far it has moved.

A toe is *held* on a step when it is loaded now (pressing with at least ``slip_load``) and was in
the stance before. A held toe keeps its anchor, and its slip is its distance from it; every other
toe is anchored where it is now (its slip is zero), so a toe that lands, or carries no load,
starts again from zero. Positions are plain floats, 18 leg-major values [m]: numpy's per-call cost
dominates on six toes.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

from planner import N_LEGS


class SlipTracker:
    """Anchors and motions of the six toes over an episode.

    Use :meth:`reset` with the toes' positions after the environment's reset; after each readout,
    :meth:`offsets` then :meth:`measured` (the caller computes the offsets' norms together with
    its other row norms), then :meth:`hold` with the step's loaded legs.
    """

    def __init__(self) -> None:
        self.toes: list[float] = [0.0] * (3 * N_LEGS)
        """Where each toe is, as of the last readout, 18 leg-major values [m]."""
        self.anchors: list[float] = [0.0] * (3 * N_LEGS)
        """Where each toe was anchored, 18 leg-major values [m]."""
        self.moved: list[float] = [0.0] * N_LEGS
        """How far each toe moved between the last two readouts [m]."""
        self.drift: list[float] = [0.0] * N_LEGS
        """How far each toe is from its anchor, as of the last readout [m]."""
        self.max_slip = 0.0
        """The largest slip of a held toe since the reset [m]."""

    def reset(self, toes: list[float]) -> None:
        """Anchor every toe where it is (18 leg-major values [m]) and forget the largest slip."""
        self.anchors = self.toes = toes
        self.max_slip = 0.0

    def offsets(self, toes: list[float]) -> list[float]:
        """36 values [m], rows of 3: each toe's motion since the last readout to ``toes`` (18), then
        its offset from its anchor."""
        return list(map(operator.sub, toes + toes, self.toes + self.anchors))

    def measured(self, toes: list[float], moved: list[float], drift: list[float]) -> None:
        """Record a readout: the toes now (18 values [m]) and the norms of :meth:`offsets` (six each)."""
        self.toes, self.moved, self.drift = toes, moved, drift

    def hold(self, loaded: Sequence[bool],
             in_stance_before: Sequence[bool]) -> tuple[list[float], list[float]]:
        """Re-anchor the toes not held (see the module docstring) and return the held toes' motion
        in the step and slip since they were loaded, six values each [m] (zero for the others)."""
        held = [now and before for now, before in zip(loaded, in_stance_before)]
        self.anchors = [anchor if held[i // 3] else toe
                        for i, (anchor, toe) in enumerate(zip(self.anchors, self.toes))]
        moved = [m if h else 0.0 for m, h in zip(self.moved, held)]
        slip = [d if h else 0.0 for d, h in zip(self.drift, held)]
        self.max_slip = max(self.max_slip, max(slip))
        return moved, slip
