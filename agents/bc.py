"""Behaviour cloning: supervised regression of a stable-baselines3 PPO policy onto expert demonstrations.

The policy is PPO's own ``MlpPolicy`` inside a :class:`stable_baselines3.PPO` model, so the result is
saved and loaded like any PPO model and PPO training can start from it (``PPO.load(path, env=...)``
then ``learn``). The loss is the mean squared error between the policy's mean action and the
expert's; the observations are standardised inside the policy by :class:`NormalizedExtractor`
with statistics fixed from the demonstrations (they travel with the saved model).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from tqdm.auto import tqdm

from agents.demonstrations import Demonstrations


class NormalizedExtractor(BaseFeaturesExtractor):
    """Flattens and standardises observations with fixed statistics: ``(obs - mean) / std``, clipped to ±clip.

    Args:
        observation_space: a flat Box space.
        mean: per-feature mean, (obs_dim,); None: 0.
        std: per-feature standard deviation, (obs_dim,); None: 1.
        clip: bound on the standardised features.
    """

    def __init__(self, observation_space: gym.spaces.Box, mean=None, std=None, clip: float = 10.0) -> None:
        dim = int(np.prod(observation_space.shape))
        super().__init__(observation_space, features_dim=dim)
        mean = np.zeros(dim) if mean is None else np.asarray(mean, dtype=np.float32)
        std = np.ones(dim) if std is None else np.asarray(std, dtype=np.float32)
        if mean.shape != (dim,) or std.shape != (dim,):
            raise ValueError(f"NormalizedExtractor: mean and std must have shape ({dim},), "
                             f"got {mean.shape} and {std.shape}")
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))
        self.clip = clip

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        flat = observations.flatten(start_dim=1)
        return torch.clamp((flat - self.mean) / self.std, -self.clip, self.clip)


def observation_statistics(observations: np.ndarray, floor: float = 0.01) -> tuple[list[float], list[float]]:
    """Per-feature mean and standard deviation, the latter at least ``floor``, as lists for policy_kwargs.

    The floor matters: a feature the expert keeps nearly constant (the body's error to the plan,
    ~1e-5 m) would otherwise be divided by its tiny spread, and the learner's first small
    deviation would look like a huge one.
    """
    mean = observations.mean(axis=0)
    std = np.maximum(observations.std(axis=0), floor)
    return mean.astype(float).tolist(), std.astype(float).tolist()


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning settings.

    Attributes:
        epochs: passes over the demonstrations.
        batch_size: samples per gradient step.
        learning_rate: Adam step size.
        net_arch: hidden layer sizes of the policy and value networks.
        log_std_init: initial log standard deviation of PPO's Gaussian (small: start close to the expert).
        seed: seed of the network initialisation and the batch order.
    """

    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 1e-3
    net_arch: tuple[int, ...] = (256, 256)
    log_std_init: float = -2.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.learning_rate <= 0:
            raise ValueError(f"BCConfig: epochs, batch_size and learning_rate must be positive, got {self}")


def make_policy_model(env: gym.Env, demonstrations: Demonstrations | None, config: BCConfig,
                      tensorboard_log: str | None = None) -> PPO:
    """A fresh PPO model whose policy standardises observations with the demonstrations' statistics."""
    extractor_kwargs = {}
    if demonstrations is not None and len(demonstrations):
        mean, std = observation_statistics(demonstrations.observations)
        extractor_kwargs = {"mean": mean, "std": std}
    policy_kwargs = {"features_extractor_class": NormalizedExtractor,
                     "features_extractor_kwargs": extractor_kwargs, "net_arch": list(config.net_arch),
                     "log_std_init": config.log_std_init}
    return PPO("MlpPolicy", env, policy_kwargs=policy_kwargs, seed=config.seed, device="cpu", verbose=0,
               tensorboard_log=tensorboard_log)


def fit_policy(model: PPO, demonstrations: Demonstrations, config: BCConfig,
               progress: bool = False) -> list[float]:
    """Regress ``model``'s mean action onto the demonstrations' actions; the mean loss of each epoch."""
    if len(demonstrations) == 0:
        raise ValueError("fit_policy: no demonstrations to learn from")
    policy = model.policy
    expected = policy.observation_space.shape
    if demonstrations.observations.shape[1:] != expected:
        shape = demonstrations.observations.shape[1:]
        raise ValueError(f"demonstrations have observations of shape {shape}, "
                         f"the policy expects {expected}: were they recorded on another environment version?")
    obs = torch.as_tensor(demonstrations.observations)
    target = torch.as_tensor(demonstrations.actions)
    optimizer = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
    generator = torch.Generator().manual_seed(config.seed)
    policy.set_training_mode(True)
    losses = []
    for _ in tqdm(range(config.epochs), desc="behaviour cloning", disable=not progress, leave=False):
        order = torch.randperm(len(obs), generator=generator)
        total = 0.0
        for start in range(0, len(obs), config.batch_size):
            batch = order[start:start + config.batch_size]
            mean_action = policy.get_distribution(obs[batch]).distribution.mean
            loss = torch.mean((mean_action - target[batch]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        losses.append(total / len(obs))
    policy.set_training_mode(False)
    return losses


def train_bc(env: gym.Env, demonstrations: Demonstrations, config: BCConfig = BCConfig(),
             progress: bool = False) -> tuple[PPO, list[float]]:
    """Behaviour cloning: a PPO model (spaces from ``env``) fitted to the demonstrations; the epoch losses."""
    model = make_policy_model(env, demonstrations, config)
    losses = fit_policy(model, demonstrations, config, progress=progress)
    return model, losses
