"""The plans shipped with the package for the built-in scenarios, and planning a custom terrain.

``climb_env/plans/<scenario>.json`` holds the :class:`~planner.ClimbPlan` of each built-in
scenario of :mod:`planner.scenarios` with its default arguments, made by
``python -m climb_env make-plans`` (the posture MICP takes up to a few seconds per scenario with the
branch-and-bound, up to 90 s with SCIP, so the environment loads them instead of planning when it
is made). Each plan keeps the settings that made it (the shipped ones were made with SCIP);
``tests/climb_env/test_plan_store.py`` checks that they still match the planner.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from climb_env.errors import InvalidValueError
from planner import ClimbPlan, Hexapod, PostureSettings, Terrain, plan_climb, rounds_to_goal, scenarios

PLAN_DIR = Path(__file__).parent / "plans"
"""Folder of the shipped plans."""
POSTURE_TIME_LIMIT = 120.0
"""Time limit of the posture MICP when planning [s]."""


def plan_path(name: str) -> Path:
    """Where the shipped plan of the built-in scenario ``name`` lives."""
    return PLAN_DIR / f"{name}.json"


def make_plan(terrain: Terrain, rounds: int | None = None, hexapod: Hexapod | None = None,
              time_limit: float = POSTURE_TIME_LIMIT) -> ClimbPlan:
    """Plan a climb on ``terrain`` with the planner's defaults (posture MICP by the branch-and-bound,
    then forces)."""
    hexapod = hexapod if hexapod is not None else Hexapod()
    rounds = rounds if rounds is not None else rounds_to_goal(terrain)
    return plan_climb(terrain, rounds, hexapod=hexapod, posture=PostureSettings(time_limit=time_limit))


def shipped_plan(name: str) -> ClimbPlan:
    """The shipped plan of the built-in scenario ``name``; planned now (slowly) if it is missing."""
    if name not in scenarios.BUILT_IN:
        names = sorted(scenarios.BUILT_IN)
        raise InvalidValueError("scenario", name, f"be one of {names} or a planner.Terrain", message=(
            f"unknown scenario {name!r}; choose one of {names} or pass a planner.Terrain"))
    path = plan_path(name)
    if path.exists():
        return ClimbPlan.load(path)
    warnings.warn(f"no shipped plan at {path}: planning {name!r} now (run `python -m climb_env "
                  "make-plans` to ship one)", stacklevel=2)
    return make_plan(scenarios.by_name(name), scenarios.ROUNDS[name])


def make_plans(names=None, folder: Path = PLAN_DIR) -> dict[str, ClimbPlan]:
    """Plan every built-in scenario (or ``names``) and write the plans to ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    result = {}
    for name in names if names is not None else sorted(scenarios.BUILT_IN):
        plan = make_plan(scenarios.by_name(name), scenarios.ROUNDS[name])
        if not plan.found:
            raise RuntimeError(f"scenario {name!r}: the planner found no climb: {plan.reason}")
        plan.save(folder / f"{name}.json")
        result[name] = plan
    return result
