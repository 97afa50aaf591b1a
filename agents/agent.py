"""The one interface every agent shares: ``predict(observation, deterministic=True) -> action``.

The planner, behaviour cloning, DAgger, PPO and SAC all answer it, so the evaluation treats them
alike. An agent that needs the environment itself (the planner reads the measured stance) also
has ``attach(env)``, which the evaluation calls after making each environment.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}


@runtime_checkable
class Agent(Protocol):
    def predict(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The action (18,) for one observation."""


class ModelAgent:
    """A stable-baselines3 model (PPO, SAC, or a PPO policy trained by BC/DAgger) as an :class:`Agent`.

    Args:
        model: the trained model.
        name: how tables and plots call it.
    """

    def __init__(self, model: BaseAlgorithm, name: str | None = None) -> None:
        self.model = model
        self.name = name or type(model).__name__

    def predict(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        action, _ = self.model.predict(observation, deterministic=deterministic)
        return action

    def attach(self, env: gym.Env) -> None:
        """Nothing to do: the model acts on observations alone."""

    def __getstate__(self) -> dict:
        # Sent to evaluation workers as the model's saved zip: the model itself holds the
        # environment it was trained in, whose solvers cannot be pickled.
        buffer = io.BytesIO()
        self.model.save(buffer)
        return {"name": self.name, "algorithm": type(self.model), "model": buffer.getvalue()}

    def __setstate__(self, state: dict) -> None:
        self.name = state["name"]
        self.model = state["algorithm"].load(io.BytesIO(state["model"]), device="cpu")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        self.model.save(path)
        return path if path.suffix == ".zip" else path.with_suffix(".zip")

    @classmethod
    def load(cls, path: str | Path, name: str | None = None, device: str = "cpu") -> ModelAgent:
        """Load a saved PPO or SAC model (BC and DAgger save PPO ones); the file says which."""
        path = Path(path)
        model = algorithm_of(path).load(path, device=device)
        return cls(model, name or path.stem)


def algorithm_of(path: str | Path) -> type[BaseAlgorithm]:
    """The stable-baselines3 class a saved model's zip file was written by (PPO or SAC)."""
    path = Path(path)
    if not path.exists() and path.with_suffix(".zip").exists():
        path = path.with_suffix(".zip")
    if not path.exists():
        raise FileNotFoundError(f"no saved model at {path}")
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    module = data.get("policy_class", {}).get("__module__", "")
    if module.startswith("stable_baselines3.sac"):
        return SAC
    if module.startswith("stable_baselines3.common.policies"):
        return PPO
    raise ValueError(f"{path}: policy class from '{module}' is neither PPO's nor SAC's; load it with "
                     "stable_baselines3 yourself and wrap it in agents.ModelAgent")


class RandomAgent:
    """Uniformly random actions, from a generator seeded by its ``seed`` and the episode's seed.

    The baseline the safety filter is tested against: on the same seeded episodes it proposes the
    same action sequences with and without the filter.
    """

    name = "random"

    def __init__(self, action_space: gym.spaces.Box | None = None, seed: int = 0) -> None:
        self.seed = seed
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def attach(self, env: gym.Env) -> None:
        self.action_space = env.action_space

    def reset(self, episode_seed: int) -> None:
        """Start an episode: the proposals depend on ``(seed, episode_seed)`` only."""
        self.rng = np.random.default_rng([self.seed, episode_seed])

    def predict(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        if self.action_space is None:
            raise RuntimeError("RandomAgent has no action space: call attach(env) or pass action_space=")
        space = self.action_space
        return self.rng.uniform(space.low, space.high).astype(space.dtype)
