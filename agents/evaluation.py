"""Evaluation: every agent on the same seeded episodes, with and without the safety filter.

``evaluate`` runs one agent for ``episodes`` episodes with reset seeds ``seed, seed + 1, ...`` (so
two agents evaluated with the same seed face the same initial states and randomisation) and
returns per-episode metrics and their summary. ``write_report`` puts a markdown table, a plot and
the raw metrics of several evaluations into a run folder.

Metrics per episode: success (``info["is_success"]``), height climbed (the body's rise from the
reset pose [m]), a fall (terminated without success; its ``termination_reason``), steps with
``info["cost"] > 0``, the lowest measured ``info["s_mu"]`` and ``info["s_tau"]``, the mean filter
correction [N] (0 without the filter), the servos' mechanical energy (``info["energy"]`` summed)
[J] and the wall time per step (the agent's ``predict`` plus the environment's ``step``, the
filter included) [ms]. Summaries carry 95 % confidence intervals (:mod:`agents.statistics`):
Wilson's for the success and fall rates, a seeded BCa bootstrap for the means.

Episodes are independent and seeded, so they can run anywhere: in this process (the default), over
local processes or as Ray tasks (``backend``, :mod:`planner.parallel`), with the same metrics but
the wall time per step.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from agents.agent import Agent
from agents.envs import EnvConfig, make_env
from agents.rl import is_fall
from agents.statistics import Interval, mean_interval, rate_interval
from agents.workers import init_torch_worker
from planner import Backend, parallel_map


@dataclass(frozen=True)
class EpisodeMetrics:
    """One evaluated episode.

    Attributes:
        seed: its reset seed.
        success: the plan was completed.
        fell: terminated without success.
        termination_reason: why it terminated ("" when it did not, or succeeded).
        steps: environment steps.
        episode_return: sum of rewards.
        height_climbed: body height at the end minus at the reset [m].
        cost_steps: steps with ``info["cost"] > 0``.
        min_s_mu: lowest measured friction safety factor over the steps.
        min_s_tau: lowest measured torque safety factor over the steps.
        mean_filter_correction: mean ``info["filter_correction"]`` [N], 0 without the filter.
        filter_infeasible_steps: steps where the filter found no safe forces.
        time_per_step: wall time of predict + step, averaged [s].
        energy: the servos' mechanical work over the episode [J].
    """

    seed: int
    success: bool
    fell: bool
    termination_reason: str
    steps: int
    episode_return: float
    height_climbed: float
    cost_steps: int
    min_s_mu: float
    min_s_tau: float
    mean_filter_correction: float
    filter_infeasible_steps: int
    time_per_step: float
    energy: float = 0.0


@dataclass(frozen=True)
class EvaluationSummary:
    """The episodes of one (agent, filter) pair summed up.

    Attributes:
        name: the agent's name.
        scenario: the scenario evaluated on.
        safety_filter: whether the filter was on.
        episodes: number of episodes.
        success_rate: fraction of successful episodes.
        mean_height_climbed: mean height climbed [m].
        falls: episodes that ended in a fall.
        cost_steps: steps with a safety violation, over all episodes.
        steps: environment steps over all episodes.
        min_s_mu: lowest measured S_mu over all episodes.
        min_s_tau: lowest measured S_tau over all episodes.
        mean_filter_correction: mean filter correction per step [N].
        time_per_step_ms: mean wall time per step [ms].
        success: the success rate with its 95 % interval.
        fall_rate: the fraction of episodes that fell, with its interval.
        height: the mean height climbed [m] with its interval.
        least_s_mu: the mean over episodes of each one's least measured S_mu, with its interval.
        energy: the mean mechanical energy per episode [J] with its interval.
    """

    name: str
    scenario: str
    safety_filter: bool
    episodes: int
    success_rate: float
    mean_height_climbed: float
    falls: int
    cost_steps: int
    steps: int
    min_s_mu: float
    min_s_tau: float
    mean_filter_correction: float
    time_per_step_ms: float
    success: Interval
    fall_rate: Interval
    height: Interval
    least_s_mu: Interval
    energy: Interval


@dataclass(frozen=True)
class EvaluationResult:
    """Per-episode metrics and their summary."""

    episodes: tuple[EpisodeMetrics, ...]
    summary: EvaluationSummary


def _finite_min(values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(min(finite)) if finite else float("nan")


def _body_height(env: gym.Env) -> float:
    return float(env.unwrapped.sim.body_state().position[2])


def run_episode(agent: Agent, env: gym.Env, seed: int) -> EpisodeMetrics:
    """One episode of ``agent`` in ``env`` from ``env.reset(seed=seed)``; an agent with a
    ``reset(seed)`` method is told the episode's seed first (the random agent reseeds from it)."""
    obs, info = env.reset(seed=seed)
    if hasattr(agent, "reset"):
        agent.reset(seed)
    start_height = _body_height(env)
    steps = cost_steps = infeasible = 0
    episode_return = correction = elapsed = energy = 0.0
    s_mu, s_tau = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        tic = time.perf_counter()
        action = agent.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        elapsed += time.perf_counter() - tic
        steps += 1
        episode_return += float(reward)
        cost_steps += int(info.get("cost", 0.0) > 0)
        energy += float(info.get("energy", 0.0))
        s_mu.append(float(info.get("s_mu", float("nan"))))
        s_tau.append(float(info.get("s_tau", float("nan"))))
        if "filter_correction" in info:
            correction += float(info["filter_correction"])
            infeasible += int(not info["filter_feasible"])
    success = bool(info.get("is_success", False))
    fell = is_fall(info, terminated)
    reason = str(info.get("termination_reason", "")) if fell else ""
    climbed = _body_height(env) - start_height
    return EpisodeMetrics(seed, success, fell, reason, steps, episode_return, climbed, cost_steps,
                          _finite_min(s_mu), _finite_min(s_tau), correction / max(steps, 1),
                          infeasible, elapsed / max(steps, 1), energy)


def summarize(name: str, scenario: str, safety_filter: bool,
              episodes: Sequence[EpisodeMetrics]) -> EvaluationSummary:
    steps = sum(e.steps for e in episodes)
    n = len(episodes)
    intervals = (rate_interval(sum(e.success for e in episodes), n),
                 rate_interval(sum(e.fell for e in episodes), n),
                 mean_interval([e.height_climbed for e in episodes]),
                 mean_interval([e.min_s_mu for e in episodes]),
                 mean_interval([e.energy for e in episodes]))
    return EvaluationSummary(
        name, scenario, safety_filter, len(episodes),
        float(np.mean([e.success for e in episodes])),
        float(np.mean([e.height_climbed for e in episodes])),
        sum(e.fell for e in episodes), sum(e.cost_steps for e in episodes), steps,
        _finite_min([e.min_s_mu for e in episodes]), _finite_min([e.min_s_tau for e in episodes]),
        sum(e.mean_filter_correction * e.steps for e in episodes) / max(steps, 1),
        1e3 * sum(e.time_per_step * e.steps for e in episodes) / max(steps, 1), *intervals)


def _episode(task: tuple) -> EpisodeMetrics:
    agent, config, seed = task
    # A fresh environment per episode: a PyBullet world carries contact state across resets,
    # so an episode is only exactly the same for every agent when it starts from a new one.
    env = make_env(config)
    try:
        if hasattr(agent, "attach"):
            agent.attach(env)
        return run_episode(agent, env, seed)
    finally:
        env.close()


def evaluate(agent: Agent, scenario: str | None = None, episodes: int = 5, seed: int = 0,
             filter: bool = False, *, name: str | None = None, env_config: EnvConfig | None = None,
             max_episode_steps: int | None = None, run_dir: str | Path | None = None,
             progress: bool = False, backend: Backend | None = None) -> EvaluationResult:
    """Evaluate ``agent`` on ``episodes`` seeded episodes (reset seeds ``seed, seed + 1, ...``).

    Args:
        agent: anything with ``predict(obs, deterministic=True) -> action``; its ``attach(env)``
            is called first when it has one (the planner reads the simulator).
        scenario: built-in scenario name (default: ``env_config.scenario``, else "steps").
        filter: wrap the environment in the safety filter (overrides ``env_config.safety_filter``).
        name: how tables call the agent (default: its ``name`` attribute or class name).
        env_config: the rest of the environment's settings (mu, randomisation, filter factors).
        max_episode_steps: time limit (overrides ``env_config.max_episode_steps``).
        run_dir: if given, the table, plot and metrics are written there.
        backend: where the episodes run (None: one after the other in this process).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    base = env_config if env_config is not None else EnvConfig()
    config = base.replace(scenario=scenario or base.scenario, safety_filter=bool(filter),
                          max_episode_steps=max_episode_steps or base.max_episode_steps)
    name = name or getattr(agent, "name", type(agent).__name__)
    label = f"{name}{' + filter' if filter else ''}"
    tasks = [(agent, config, seed + i) for i in range(episodes)]
    episodes_run = (map(_episode, tasks) if backend is None
                    else parallel_map(_episode, tasks, backend, initializer=init_torch_worker))
    metrics = tuple(tqdm(episodes_run, total=episodes, desc=label, disable=not progress, leave=False))
    result = EvaluationResult(metrics, summarize(name, config.scenario, config.safety_filter, metrics))
    if run_dir is not None:
        write_report([result], run_dir)
    return result


def _number(value: float, digits: int) -> str:
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "inf"
    return f"{value:.{digits}f}"


def _interval(value: Interval, digits: int, percent: bool = False) -> str:
    if math.isnan(value.value):
        return "-"
    k = 100.0 if percent else 1.0
    unit = " %" if percent else ""
    return (f"{k * value.value:.{digits}f}{unit} [{k * value.low:.{digits}f}, "
            f"{k * value.high:.{digits}f}]")


def comparison_table(summaries: Sequence[EvaluationSummary]) -> str:
    """A markdown table, one row per (agent, filter), with 95 % intervals in brackets."""
    header = ("| agent | filter | episodes | success | falls | height climbed [m] | least S_mu (mean) | "
              "min S_mu | min S_tau | energy [J] | cost steps | filter correction [N] | ms/step |")
    rows = [header, "|" + "---|" * 13]
    for s in summaries:
        rows.append(f"| {s.name} | {'on' if s.safety_filter else 'off'} | {s.episodes} | "
                    f"{_interval(s.success, 0, True)} | {_interval(s.fall_rate, 0, True)} | "
                    f"{_interval(s.height, 3)} | {_interval(s.least_s_mu, 2)} | {_number(s.min_s_mu, 2)} | "
                    f"{_number(s.min_s_tau, 2)} | {_interval(s.energy, 0)} | {s.cost_steps}/{s.steps} | "
                    f"{_number(s.mean_filter_correction, 1) if s.safety_filter else '-'} | "
                    f"{_number(s.time_per_step_ms, 2)} |")
    return "\n".join(rows)


def plot_comparison(summaries: Sequence[EvaluationSummary], path: str | Path) -> Path:
    """Bars of success rate, falls, height climbed and least S_mu per (agent, filter), each with
    its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.plots import save_figure

    labels = [f"{s.name}{' + filter' if s.safety_filter else ''}" for s in summaries]
    colors = ["tab:green" if s.safety_filter else "tab:blue" for s in summaries]
    panels = [("success rate", [s.success for s in summaries]),
              ("falls / episode", [s.fall_rate for s in summaries]),
              ("height climbed [m]", [s.height for s in summaries]),
              ("least measured S_mu (mean over episodes)", [s.least_s_mu for s in summaries])]
    width = max(4.0, 0.45 * len(summaries) + 1.5)  # per panel [inch]: room for every bar's label
    fig, axes = plt.subplots(2, 2, figsize=(2 * width, 8.0))
    for ax, (title, intervals) in zip(axes.ravel(), panels):
        values = np.array([i.value for i in intervals])
        errors = np.abs([[i.value - i.low for i in intervals], [i.high - i.value for i in intervals]])
        ax.bar(range(len(values)), values, color=colors, yerr=np.nan_to_num(errors), capsize=3)
        ax.set_xticks(range(len(values)), labels, fontsize=8, rotation=60, ha="right")
        ax.set_title(title)
    scenario = summaries[0].scenario if summaries else ""
    fig.suptitle(f"TwoWallClimb-v0, scenario {scenario}: blue without, green with the safety filter "
                 "(bars: 95 % intervals)")
    return save_figure(fig, path)


def write_report(results: Sequence[EvaluationResult], run_dir: str | Path, title: str = "Comparison") -> Path:
    """Write ``comparison.md`` (table), ``comparison.png`` (plot) and ``episodes.json`` into ``run_dir``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    summaries = [r.summary for r in results]
    table = comparison_table(summaries)
    (run_dir / "comparison.md").write_text(f"# {title}\n\n{table}\n")
    plot_comparison(summaries, run_dir / "comparison.png")
    raw = [{"summary": asdict(r.summary), "episodes": [asdict(e) for e in r.episodes]} for r in results]
    (run_dir / "episodes.json").write_text(json.dumps(raw, indent=2, default=float))
    return run_dir / "comparison.md"
