"""Learning curves: success and fall rates against environment steps, over training seeds.

Each training run's ``training.json`` holds its episode log (:class:`~agents.rl.SafetyMonitor`:
the environment steps when each episode ended, whether it succeeded, whether it fell).
:func:`learning_curves` bins the episodes of every seed of a configuration by environment steps;
per bin, the rate over all seeds' episodes with its Wilson 95 % interval
(:func:`agents.statistics.rate_interval`) is the curve and its band, and each seed's own rate is a
thin line, so that the spread between seeds shows beside the sampling error.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.statistics import Interval, rate_interval


@dataclass(frozen=True)
class Curve:
    """One configuration's rate per bin of environment steps.

    Attributes:
        steps: the bins' upper edges [environment steps], (B,).
        pooled: per bin, the rate over every seed's episodes with its interval (NaN: no episode).
        per_seed: each seed's rate per bin, (S, B) (NaN where a seed has no episode in a bin).
        episodes: episodes per bin over all seeds, (B,).
    """

    steps: np.ndarray
    pooled: tuple[Interval, ...]
    per_seed: np.ndarray
    episodes: np.ndarray


def episode_log(run_dir: str | Path) -> np.ndarray:
    """(steps, success, fall) of every training episode of a run, (E, 3); raises with what to do
    when the run has no log."""
    path = Path(run_dir) / "training.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: train the run first (train.py train or sweep)")
    log = json.loads(path.read_text())["training_safety"].get("episode_log")
    if log is None:
        raise ValueError(f"{path} has no episode log: it was trained before the log was kept; train it again")
    return np.asarray(log, dtype=float).reshape(-1, 3)


def learning_curves(runs: Sequence[str | Path], total_steps: int, bins: int = 10) -> dict[str, Curve]:
    """The success and fall curves (``"success"``, ``"falls"``) of one configuration trained once
    per seed (``runs``: their run folders) for ``total_steps`` each, in ``bins`` bins."""
    if bins < 1 or total_steps < 1:
        raise ValueError(f"bins and total_steps must be positive, got {bins}, {total_steps}")
    logs = [episode_log(run) for run in runs]
    edges = np.linspace(0, total_steps, bins + 1)
    curves = {}
    for name, column in (("success", 1), ("falls", 2)):
        per_seed = np.full((len(logs), bins), np.nan)
        counts, totals = np.zeros(bins, int), np.zeros(bins, int)
        for s, log in enumerate(logs):
            which = np.clip(np.searchsorted(edges, log[:, 0], side="left") - 1, 0, bins - 1)
            for b in range(bins):
                events = log[which == b, column]
                if events.size:
                    per_seed[s, b] = events.mean()
                    counts[b] += int(events.sum())
                    totals[b] += events.size
        pooled = tuple(rate_interval(c, t) for c, t in zip(counts, totals))
        curves[name] = Curve(edges[1:], pooled, per_seed, totals)
    return curves


def plot_learning_curves(configurations: Mapping[str, Sequence[str | Path]], total_steps: int,
                         path: str | Path, bins: int = 10) -> Path:
    """Success and fall rate against environment steps, one line (with its band) per configuration
    (``{label: run folders of its seeds}``), in two panels; saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.plots import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True)
    for k, (label, runs) in enumerate(configurations.items()):
        curves = learning_curves(runs, total_steps, bins)
        color = f"C{k}"
        for ax, name in zip(axes, ("success", "falls")):
            curve = curves[name]
            value = np.array([i.value for i in curve.pooled])
            low, high = np.array([i.low for i in curve.pooled]), np.array([i.high for i in curve.pooled])
            ax.plot(curve.steps, value, color=color, label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(curve.steps, low, high, color=color, alpha=0.2, linewidth=0)
            for seed_rate in curve.per_seed:
                ax.plot(curve.steps, seed_rate, color=color, linewidth=0.6, alpha=0.5)
    for ax, title in zip(axes, ("success rate of training episodes", "fall rate of training episodes")):
        ax.set_xlabel("environment steps")
        ax.set_title(title)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("episodes pooled over seeds per bin: rate and Wilson 95 % band; thin lines: each seed",
                 fontsize=9)
    return save_figure(fig, path, dpi=120)
