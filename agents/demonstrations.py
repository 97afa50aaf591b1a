"""Expert demonstrations: observations with the planner's action at each, recorded and saved as ``.npz``.

One recorder serves behaviour cloning and DAgger: an *acting* policy drives the environment while
the expert labels every visited state with ``env.unwrapped.expert_action()`` (the plan's forces
made safe at the measured stance). For BC the expert acts itself (optionally with exploration
noise, so the data covers small deviations); for DAgger the learner acts, mixed with the expert
by ``beta``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """State-action pairs labelled by the expert.

    Attributes:
        observations: observations, (N, obs_dim) float32.
        actions: the expert's actions at them, (N, 18) float32, in [-1, 1].
        episode_starts: whether each sample is the first of an episode, (N,) bool.
        episode_successes: whether each recorded episode ended in success, (E,) bool.
        scenario: the scenario they were recorded on.
    """

    observations: np.ndarray
    actions: np.ndarray
    episode_starts: np.ndarray
    episode_successes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    scenario: str = ""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        obs = np.asarray(self.observations, dtype=np.float32)
        actions = np.asarray(self.actions, dtype=np.float32)
        starts = np.asarray(self.episode_starts, dtype=bool)
        if obs.ndim != 2 or actions.ndim != 2:
            raise ValueError("Demonstrations: observations (N, obs_dim) and actions (N, act_dim) "
                             f"must be 2-D, got {obs.shape} and {actions.shape}")
        if not len(obs) == len(actions) == len(starts):
            raise ValueError(f"Demonstrations: {len(obs)} observations, {len(actions)} actions and "
                             f"{len(starts)} episode_starts must match")
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(actions))):
            raise ValueError("Demonstrations contain NaN or inf")
        set_(self, "observations", obs)
        set_(self, "actions", actions)
        set_(self, "episode_starts", starts)
        set_(self, "episode_successes", np.asarray(self.episode_successes, dtype=bool))

    def __len__(self) -> int:
        return len(self.observations)

    @property
    def n_episodes(self) -> int:
        return int(self.episode_starts.sum())

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` file (the suffix is added when missing)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, observations=self.observations, actions=self.actions,
                            episode_starts=self.episode_starts, episode_successes=self.episode_successes,
                            scenario=np.array(self.scenario))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Demonstrations:
        with np.load(Path(path)) as data:
            return cls(data["observations"], data["actions"], data["episode_starts"],
                       data["episode_successes"], str(data["scenario"]))

    def __add__(self, other: Demonstrations) -> Demonstrations:
        if len(self) and len(other) and self.observations.shape[1] != other.observations.shape[1]:
            raise ValueError("cannot join demonstrations with different observation sizes")
        return Demonstrations(np.concatenate([self.observations, other.observations]),
                              np.concatenate([self.actions, other.actions]),
                              np.concatenate([self.episode_starts, other.episode_starts]),
                              np.concatenate([self.episode_successes, other.episode_successes]),
                              self.scenario or other.scenario)


def record(env: gym.Env, episodes: int, seed: int, actor: Callable[[np.ndarray], np.ndarray] | None = None,
           beta: float = 1.0, noise: float = 0.0, rng: np.random.Generator | None = None,
           progress: bool = False, scenario: str = "", knowledge: str | None = None) -> Demonstrations:
    """Run ``episodes`` episodes (reset seeds ``seed, seed + 1, ...``) and label every state with the expert.

    Args:
        env: a ``TwoWallClimb-v0`` environment (any wrappers).
        actor: the learner's deterministic policy, observation -> action; None: the expert acts.
        beta: probability that the expert acts at a step instead of ``actor`` (DAgger's mixing).
        noise: standard deviation of Gaussian noise added to the executed action (action units);
            the recorded label stays the clean expert action.
        rng: the generator for mixing and noise (default: seeded from ``seed``).
        knowledge: what the labelling expert knows of a randomised episode
            (``env.unwrapped.expert_action(knowledge)``; None: the environment's
            ``expert_knowledge``; the environment rejects a value it has no expert for).
            ``"payload"`` or ``"privileged"`` in a nominal environment is a teacher: its labels use
            the drawn payload, or the drawn friction and payload, which the learner, acting on
            observations alone, never sees.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta}")
    rng = rng if rng is not None else np.random.default_rng(seed)
    expert = env.unwrapped.expert_action
    low, high = env.action_space.low, env.action_space.high
    observations, actions, starts, successes = [], [], [], []
    for episode in tqdm(range(episodes), desc="demonstrations", disable=not progress, leave=False):
        obs, _ = env.reset(seed=seed + episode)
        done, first, info = False, True, {}
        while not done:
            label = np.asarray(expert(knowledge), dtype=np.float32)
            observations.append(np.asarray(obs, dtype=np.float32))
            actions.append(label)
            starts.append(first)
            first = False
            act = label if actor is None or rng.random() < beta else np.asarray(actor(obs), dtype=np.float32)
            if noise > 0:
                act = act + rng.normal(scale=noise, size=act.shape).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(np.clip(act, low, high))
            done = terminated or truncated
        successes.append(bool(info.get("is_success", False)))
    return Demonstrations(np.array(observations), np.array(actions), np.array(starts), np.array(successes),
                          scenario)
