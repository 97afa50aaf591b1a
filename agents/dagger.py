"""DAgger (Ross et al., 2011): the learner drives, the expert relabels the states it visits.

Start from behaviour cloning on expert demonstrations; then, for each iteration, roll out a mix of
expert (probability ``beta``) and learner, label every visited state with the planner's action at
the measured stance, add the samples to the data set and fit the policy again on all of it.
``beta`` decays geometrically, so the later iterations see the learner's own mistakes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

from agents.bc import BCConfig, fit_policy, make_policy_model
from agents.demonstrations import Demonstrations, record


@dataclass(frozen=True)
class DAggerConfig:
    """DAgger settings.

    Attributes:
        iterations: rounds of learner rollouts and relabelling after the initial BC fit.
        episodes_per_iteration: learner episodes per round.
        beta: probability that the expert acts in the first round.
        beta_decay: ``beta`` is multiplied by it every round.
        bc: the supervised fit of each round.
        teacher: what the expert that labels the learner's states knows of a randomised episode
            (:func:`~agents.demonstrations.record`'s ``knowledge``; None: the environment's
            ``expert_knowledge``; ``"payload"`` or ``"privileged"``: a teacher that knows the drawn
            payload, or the drawn friction and payload, while the learner acts on observations
            alone).
    """

    iterations: int = 3
    episodes_per_iteration: int = 3
    beta: float = 0.5
    beta_decay: float = 0.5
    bc: BCConfig = field(default_factory=BCConfig)
    teacher: str | None = None

    def __post_init__(self) -> None:
        if self.iterations < 0 or self.episodes_per_iteration < 1:
            raise ValueError(f"DAggerConfig: iterations >= 0 and episodes_per_iteration >= 1, got {self}")
        if not (0 <= self.beta <= 1 and 0 <= self.beta_decay <= 1):
            raise ValueError(f"DAggerConfig: beta and beta_decay must be in [0, 1], got {self}")


def train_dagger(env: gym.Env, demonstrations: Demonstrations, config: DAggerConfig = DAggerConfig(),
                 seed: int = 0, progress: bool = False) -> tuple[PPO, Demonstrations]:
    """DAgger from initial expert ``demonstrations``; the PPO model and the aggregated data set.

    Rollout episodes use reset seeds starting at ``seed + 10_000`` so they do not repeat the
    evaluation's seeds.
    """
    model = make_policy_model(env, demonstrations, config.bc)
    fit_policy(model, demonstrations, config.bc, progress=progress)
    data = demonstrations
    rng = np.random.default_rng(seed)
    beta = config.beta
    for iteration in range(config.iterations):
        def actor(obs: np.ndarray) -> np.ndarray:
            return model.predict(obs, deterministic=True)[0]

        first_seed = seed + 10_000 + iteration * config.episodes_per_iteration
        new = record(env, config.episodes_per_iteration, first_seed,
                     actor=actor, beta=beta, rng=rng, progress=progress, scenario=demonstrations.scenario,
                     knowledge=config.teacher)
        data = data + new
        fit_policy(model, data, config.bc, progress=progress)
        beta *= config.beta_decay
    return model, data
