"""The terrain suite: seeded, reproducible families of terrains around the built-in scenarios.

A result on the four built-in scenarios alone is not a result: they are what everything was tuned
on. The suite draws variants of each (other step heights, gaps, wall angles, obstacle positions
and sizes, walls with a band missing, payloads) from a seeded generator, each with the rounds it
is planned with, and marks some of them ``holdout``: terrains kept out of any tuning, reported
apart.

Build a suite of your own the same way: a :class:`Family` is a name and a function that draws one
:class:`SuiteTerrain` from a ``numpy.random.Generator``::

    wide = Family("wide", lambda rng, name: SuiteTerrain(
        name, "wide", scenarios.parallel(gap=rng.uniform(1.2, 1.3)), rounds=5))
    suite = terrain_suite(seed=1, per_family=3, families=(*FAMILIES, wide))
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.errors import InvalidInputError
from planner.posture.formulation import rounds_to_goal
from planner.terrain import scenarios
from planner.terrain.walls import Terrain

DEFAULT_SEED = 20261215
"""The seed of the suite the studies report on."""


@dataclass(frozen=True, eq=False)
class SuiteTerrain:
    """One terrain of the suite.

    Attributes:
        name: unique within the suite, e.g. ``"steps-2"``.
        family: the family it was drawn from.
        terrain: the walls, start and goal.
        rounds: M, the rounds it is planned with.
        payload: extra mass carried [kg].
        holdout: kept out of any tuning: reported apart.
        parameters: what was drawn, by name (for tables).
    """

    name: str
    family: str
    terrain: Terrain
    rounds: int
    payload: float = 0.0
    holdout: bool = False
    parameters: dict = field(default_factory=dict)

    def describe(self) -> str:
        """The drawn parameters in words, e.g. ``"bottom 0.71 m, height 0.18 m"``."""
        return ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                         for k, v in self.parameters.items())


@dataclass(frozen=True)
class Family:
    """A family of terrains: ``draw(rng, name)`` returns one :class:`SuiteTerrain`."""

    name: str
    draw: Callable[[np.random.Generator, str], SuiteTerrain]


def _rounded(value: float, digits: int = 3) -> float:
    return float(round(value, digits))


def _steps(rng: np.random.Generator, name: str) -> SuiteTerrain:
    bottom, height = _rounded(rng.uniform(0.65, 0.85)), _rounded(rng.uniform(0.15, 0.25))
    thickness = _rounded(rng.uniform(0.03, 0.05))
    terrain = scenarios.steps(bottom=bottom, height=height, thickness=thickness)
    return SuiteTerrain(name, "steps", terrain, rounds_to_goal(terrain),
                        parameters={"bottom [m]": bottom, "height [m]": height, "thickness [m]": thickness})


def _gap(rng: np.random.Generator, name: str) -> SuiteTerrain:
    gap = _rounded(rng.uniform(1.15, 1.25))
    terrain = scenarios.parallel(gap=gap)
    return SuiteTerrain(name, "gap", terrain, rounds_to_goal(terrain), parameters={"gap [m]": gap})


def _angled(rng: np.random.Generator, name: str) -> SuiteTerrain:
    alpha = _rounded(rng.uniform(-15.0, 24.0), 1)
    terrain = scenarios.angled(alpha, climb=0.4)
    return SuiteTerrain(name, "angled", terrain, rounds_to_goal(terrain), parameters={"alpha [deg]": alpha})


def _obstacle(rng: np.random.Generator, name: str) -> SuiteTerrain:
    low, size = _rounded(rng.uniform(0.92, 1.0)), _rounded(rng.uniform(0.2, 0.3))
    front = _rounded(rng.uniform(-0.1, 0.0))
    terrain = scenarios.obstacle(obstacle_y=(-scenarios.WALL_WIDTH / 2, front), obstacle_z=(low, low + size))
    # the detour under and in front of the obstacle: the built-in's 12 rounds
    return SuiteTerrain(name, "obstacle", terrain, scenarios.ROUNDS["obstacle"],
                        parameters={"bottom [m]": low, "size [m]": size, "front [m]": front})


def _band(rng: np.random.Generator, name: str) -> SuiteTerrain:
    low, width = _rounded(rng.uniform(0.6, 0.75)), _rounded(rng.uniform(0.06, 0.14))
    terrain = scenarios.banded(band=(low, low + width))
    return SuiteTerrain(name, "band", terrain, rounds_to_goal(terrain),
                        parameters={"band bottom [m]": low, "band width [m]": width})


def _payload(rng: np.random.Generator, name: str) -> SuiteTerrain:
    payload = _rounded(rng.uniform(1.0, 3.0), 2)
    base = ("parallel", "steps")[int(rng.integers(2))]
    terrain = scenarios.by_name(base)
    return SuiteTerrain(name, "payload", terrain, scenarios.ROUNDS[base], payload=payload,
                        parameters={"walls": base, "payload [kg]": payload})


FAMILIES: tuple[Family, ...] = (Family("steps", _steps), Family("gap", _gap), Family("angled", _angled),
                                Family("obstacle", _obstacle), Family("band", _band),
                                Family("payload", _payload))
"""The suite's families: steps (bottom, height, thickness), wall gaps, wall angles, obstacles
(height, size, front edge), walls with a band missing, payloads on the parallel or steps walls."""


def terrain_suite(seed: int = DEFAULT_SEED, per_family: int = 5, holdout_per_family: int = 1,
                  families: Sequence[Family] = FAMILIES) -> tuple[SuiteTerrain, ...]:
    """``per_family`` terrains of each family, drawn from ``numpy.random.default_rng(seed)``; the
    last ``holdout_per_family`` of each are marked ``holdout``. The same seed gives the same
    suite; each family draws from its own stream, so adding a family changes no other."""
    if per_family < 1 or not 0 <= holdout_per_family <= per_family:
        raise InvalidInputError(f"need per_family >= 1 and 0 <= holdout_per_family <= per_family, got "
                                f"{per_family}, {holdout_per_family}")
    names = [f.name for f in families]
    if len(set(names)) != len(names):
        raise InvalidInputError(f"family names must be unique, got {names}")
    suite = []
    for family in families:
        rng = np.random.default_rng([seed, zlib.crc32(family.name.encode())])
        for k in range(per_family):
            entry = family.draw(rng, f"{family.name}-{k + 1}")
            if k >= per_family - holdout_per_family:
                entry = SuiteTerrain(entry.name, entry.family, entry.terrain, entry.rounds, entry.payload,
                                     True, entry.parameters)
            suite.append(entry)
    return tuple(suite)
