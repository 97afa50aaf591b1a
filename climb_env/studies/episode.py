"""One episode of the expert on a plan, summed up: what every study of the expert runs."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from climb_env.env import TwoWallClimbEnv
from planner import ClimbPlan


@dataclass(frozen=True)
class ExpertClimb:
    """What the expert did on one plan.

    Attributes:
        outcome: ``"climbs"`` (the plan completed), ``"slips"`` (a loaded toe slid too far) or
            ``"falls"`` (anything else that ended the episode early).
        reason: the environment's termination reason.
        steps: control steps run.
        min_s_mu: the least measured S_mu of the loaded stance toes over the episode (steps where
            some toe was loaded; NaN when none was).
        max_slip: the largest slip of a loaded stance toe [m].
        seconds: wall time of the episode [s].
    """

    outcome: str
    reason: str
    steps: int
    min_s_mu: float
    max_slip: float
    seconds: float

    @property
    def climbed(self) -> bool:
        return self.outcome == "climbs"


def expert_climb(plan: ClimbPlan, mu: float | None = None, seed: int = 0, max_steps: int = 50_000,
                 **settings) -> ExpertClimb:
    """Play the expert on ``plan`` (walls of friction ``mu``, the plan's own when None) to the end of
    the episode in a fresh environment with the given :class:`~climb_env.EnvSettings` fields."""
    start = time.perf_counter()
    env = TwoWallClimbEnv(plan=plan, mu=mu, **settings)
    try:
        env.reset(seed=seed)
        steps, least, info, done = 0, math.inf, {}, False
        while not done and steps < max_steps:
            _, _, terminated, truncated, info = env.step(env.expert_action())
            steps += 1
            if info["s_mu"] > 0:  # 0: no loaded stance toe this step
                least = min(least, info["s_mu"])
            done = terminated or truncated
    finally:
        env.close()
    reason = info.get("termination_reason", "did not finish")
    outcome = "climbs" if info.get("is_success") else ("slips" if reason.startswith("slip") else "falls")
    return ExpertClimb(outcome, reason, steps, least if math.isfinite(least) else math.nan,
                       float(info.get("max_slip", math.nan)), time.perf_counter() - start)
