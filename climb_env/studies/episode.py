"""One episode, summed up: what every study of the environment runs."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from climb_env.env import TwoWallClimbEnv
from planner import ClimbPlan


@dataclass(frozen=True)
class Climb:
    """What an agent did in one episode.

    Attributes:
        outcome: ``"climbs"`` (the plan completed), ``"slips"`` (a loaded toe slid too far) or
            ``"falls"`` (anything else that ended the episode early).
        reason: the environment's termination reason.
        steps: control steps run.
        min_s_mu: the least measured S_mu of the loaded stance toes over the episode (steps where
            some toe was loaded; NaN when none was).
        max_slip: the largest slip of a loaded stance toe [m].
        seconds: wall time of the episode [s].
        interventions: steps on which the safety filter changed the action (0 without one).
    """

    outcome: str
    reason: str
    steps: int
    min_s_mu: float
    max_slip: float
    seconds: float
    interventions: int = 0

    @property
    def climbed(self) -> bool:
        return self.outcome == "climbs"


def play(env: gym.Env, act: Callable[[np.ndarray], np.ndarray], seed: int = 0,
         max_steps: int = 50_000) -> Climb:
    """Run one episode of ``env`` (a TwoWallClimb-v0, possibly wrapped) from ``reset(seed=seed)``,
    each action ``act(observation)``, to its end or ``max_steps``."""
    start = time.perf_counter()
    observation, info = env.reset(seed=seed)
    steps, least, done = 0, math.inf, False
    while not done and steps < max_steps:
        observation, _, terminated, truncated, info = env.step(act(observation))
        steps += 1
        if info["s_mu"] > 0:  # 0: no loaded stance toe this step
            least = min(least, info["s_mu"])
        done = terminated or truncated
    reason = info.get("termination_reason", "did not finish")
    outcome = "climbs" if info.get("is_success") else ("slips" if reason.startswith("slip") else "falls")
    return Climb(outcome, reason, steps, least if math.isfinite(least) else math.nan,
                 float(info.get("max_slip", math.nan)), time.perf_counter() - start,
                 int(info.get("filter_interventions", 0)))


def expert_climb(plan: ClimbPlan, mu: float | None = None, seed: int = 0, max_steps: int = 50_000,
                 **settings) -> Climb:
    """Play the expert on ``plan`` (walls of friction ``mu``, the plan's own when None) to the end of
    the episode in a fresh environment with the given :class:`~climb_env.EnvSettings` fields."""
    env = TwoWallClimbEnv(plan=plan, mu=mu, **settings)
    try:
        return play(env, lambda _: env.expert_action(), seed, max_steps)
    finally:
        env.close()

