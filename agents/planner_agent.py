"""The planner as an agent: the plan's forces made safe at the measured stance (the expert)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class PlannerAgent:
    """The expert: ``env.unwrapped.expert_action()``, the plan's forces projected onto the safe set
    at the measured stance (the force SOCP re-solved there where that set is empty).

    It reads the simulator's state, not the observation, so it needs the environment it acts in:
    pass it here or through :meth:`attach` (the evaluation does that for every episode).

    Args:
        env: the environment to act in (any wrapper around ``TwoWallClimb-v0``).
    """

    name = "planner"

    def __init__(self, env: gym.Env | None = None) -> None:
        self.env = None
        if env is not None:
            self.attach(env)

    def attach(self, env: gym.Env) -> None:
        if not hasattr(env.unwrapped, "expert_action"):
            name = type(env.unwrapped).__name__
            raise TypeError(f"PlannerAgent needs a TwoWallClimb environment, got {name}")
        self.env = env

    def predict(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The expert action (18,) for the environment's current state (``observation`` is not used)."""
        if self.env is None:
            raise RuntimeError("PlannerAgent has no environment: call attach(env) or pass env=")
        return np.asarray(self.env.unwrapped.expert_action(), dtype=np.float32)
