"""Making the environments the agents train and are evaluated on, with or without the safety filter."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

ENV_ID = "TwoWallClimb-v0"


@dataclass(frozen=True)
class EnvConfig:
    """Which environment to make.

    Attributes:
        scenario: a built-in scenario name of ``planner.scenarios`` ("parallel", "steps", ...).
        mu: friction coefficient, None for the scenario's own.
        randomize: draw mu, payload, servo stiffness and wall gap per episode (the env's option).
        safety_filter: wrap the environment in :class:`climb_env.SafetyFilter`.
        s_mu: the filter's friction safety factor (>= 1).
        s_tau: the filter's torque safety factor (>= 1).
        max_episode_steps: time limit, None for the environment's registered one.
        rounds: climb only the first this many rounds of the scenario's plan (a short horizon
            whose success is reachable in a few hundred steps); None for the whole plan.
        action_mode: ``"forces"``, ``"residual"`` or ``"internal"`` (``climb_env.EnvSettings``).
        expert_knowledge: what the expert and the filter know of a randomised episode,
            ``"nominal"`` (a baseline), ``"payload"`` (the drawn payload on the nominal walls) or
            ``"privileged"`` (an upper bound).
        projection_solver: how the expert's and the filter's projections are solved,
            ``"clarabel"`` or ``"generated"`` (``climb_env.EnvSettings``).
        filter_realisation_error: the safety filter's realisation margin
            (``climb_env.SafetyFilter``'s ``realisation_error``): None (none), a radius [N],
            ``"measured"`` or ``"transient"``.
        filter_realised_s_mu: the friction safety factor every force within that radius of the
            filter's command keeps (``SafetyFilter``'s ``realised_s_mu``, >= 1; None: its default).
        settings: further ``climb_env.EnvSettings`` fields for every environment made, e.g.
            ``{"expert_realisation_margin": 0.0}`` (a lever on or off through a whole comparison);
            a mapping, stored as sorted (name, value) pairs so that the config stays hashable. A
            field this config has an attribute for is refused here: set the attribute.
    """

    scenario: str = "steps"
    mu: float | None = None
    randomize: bool = False
    safety_filter: bool = False
    s_mu: float = 1.8
    s_tau: float = 1.0
    max_episode_steps: int | None = None
    rounds: int | None = None
    action_mode: str = "forces"
    expert_knowledge: str = "nominal"
    projection_solver: str = "clarabel"
    filter_realisation_error: float | str | None = None
    filter_realised_s_mu: float | None = None
    settings: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        from climb_env import EnvSettings

        given = dict(self.settings)   # a mapping or (name, value) pairs
        taken = sorted(set(given) & _config_keywords())
        if taken:
            raise ValueError(f"EnvConfig.settings: {', '.join(taken)} are EnvConfig attributes; "
                             "set them there")
        # A misspelt or out-of-range field fails here, named; the values are kept as EnvSettings
        # stores them (a list as a tuple, a timing dict as a GaitTiming), so that they hash.
        checked = EnvSettings().replace(**given)
        object.__setattr__(self, "settings", tuple((name, getattr(checked, name)) for name in sorted(given)))
        realised = self.filter_realised_s_mu
        if self.s_mu < 1 or self.s_tau < 1 or (realised is not None and realised < 1):
            raise ValueError("EnvConfig: s_mu, s_tau and filter_realised_s_mu must be >= 1, got "
                             f"{self.s_mu}, {self.s_tau}, {self.filter_realised_s_mu}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(f"EnvConfig.max_episode_steps must be positive, got {self.max_episode_steps}")
        if self.rounds is not None and self.rounds < 1:
            raise ValueError(f"EnvConfig.rounds must be positive, got {self.rounds}")
        from climb_env.safety_filter import is_realisation_error

        if not is_realisation_error(self.filter_realisation_error):
            raise ValueError("EnvConfig.filter_realisation_error must be None, a force >= 0 [N], "
                             f"'measured' or 'transient', got {self.filter_realisation_error!r}")

    def replace(self, **changes) -> EnvConfig:
        return EnvConfig(**{**asdict(self), **changes})


def _config_keywords() -> set[str]:
    """Environment keywords :class:`EnvConfig` sets itself (its fields, and the plan and render mode
    :func:`make_env` passes), so not through ``settings``."""
    return {f.name for f in fields(EnvConfig)} | {"plan", "render_mode"}


def make_env(config: EnvConfig, render_mode: str | None = None) -> gym.Env:
    """One environment as ``config`` says (``import climb_env`` registers it)."""
    from climb_env import SafetyFilter, shipped_plan  # importing climb_env registers TwoWallClimb-v0

    kwargs = {"scenario": config.scenario, "mu": config.mu, "randomize": config.randomize,
              "render_mode": render_mode, "action_mode": config.action_mode,
              "expert_knowledge": config.expert_knowledge, "projection_solver": config.projection_solver,
              **dict(config.settings)}
    if config.rounds is not None:
        kwargs["plan"] = shipped_plan(config.scenario).first_rounds(config.rounds)
    if config.max_episode_steps is not None:
        kwargs["max_episode_steps"] = config.max_episode_steps
    env = gym.make(ENV_ID, **kwargs)
    if config.safety_filter:
        margin = ({} if config.filter_realised_s_mu is None
                  else {"realised_s_mu": config.filter_realised_s_mu})
        env = SafetyFilter(env, s_mu=config.s_mu, s_tau=config.s_tau,
                           realisation_error=config.filter_realisation_error, **margin)
    return env


def _factory(config: EnvConfig, monitor: bool) -> Callable[[], gym.Env]:
    def make() -> gym.Env:
        env = make_env(config)
        return Monitor(env) if monitor else env
    return make


def make_vec_env(config: EnvConfig, n_envs: int = 1, seed: int = 0, subprocess: bool | None = None) -> VecEnv:
    """``n_envs`` monitored copies, seeded ``seed, seed + 1, ...``.

    ``subprocess`` None uses :class:`SubprocVecEnv` for more than one environment (one PyBullet
    client per process), :class:`DummyVecEnv` for one.
    """
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    factories = [_factory(config, monitor=True) for _ in range(n_envs)]
    use_subprocess = n_envs > 1 if subprocess is None else subprocess
    vec = SubprocVecEnv(factories, start_method="forkserver") if use_subprocess else DummyVecEnv(factories)
    vec.seed(seed)
    return vec
