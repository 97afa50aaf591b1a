"""Training sweeps: one RL run per point of a grid of seeds and settings.

``sweep(base, grid)`` trains ``base`` (an :class:`~agents.rl.RLConfig`) once for every combination of
the grid's values (``{"seed": [0, 1, 2], "learning_rate": [3e-4, 1e-3], "env.safety_filter": [False,
True]}``: keys are ``RLConfig`` fields, or ``env.`` and an :class:`~agents.envs.EnvConfig` field),
each trial in its own folder under ``base.run_dir``, and sums up what each trial's training did
(falls, successes, steps with cost). Trials run over local processes (one after the other when each
uses several environments, ``n_envs > 1``, already in processes of their own) or, with
``backend="ray"``, as a Ray Tune experiment (one trial per grid point, ``n_envs`` CPUs each, on a
local Ray or a cluster), the same trainings either way. The trials that differ only in their seed
are one configuration: ``curves.png`` plots its learning curves over its seeds (:mod:`agents.curves`).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path

from agents.curves import plot_learning_curves
from agents.envs import EnvConfig
from agents.rl import RLConfig, train_rl
from agents.workers import init_torch_worker
from planner import Backend, parallel_map, start_ray

_RL_FIELDS = {f.name for f in fields(RLConfig)} - {"env", "run_dir"}
ROW = ("trial", "steps", "episodes", "falls", "successes", "cost_steps", "model_path")
"""What a sweep reports of each trial, on every backend."""
_ENV_FIELDS = {f.name for f in fields(EnvConfig)}


def trial_configs(base: RLConfig, grid: Mapping[str, Sequence]) -> list[tuple[str, RLConfig]]:
    """Every combination of the grid's values applied to ``base``, named ``key=value,...``, each with
    its own ``run_dir`` under ``base.run_dir``."""
    for key, values in grid.items():
        name = key.removeprefix("env.")
        known = _ENV_FIELDS if key.startswith("env.") else _RL_FIELDS
        if name not in known:
            raise ValueError(f"sweep key {key!r} is not an RLConfig field ({sorted(_RL_FIELDS)}) nor "
                             f"env. and an EnvConfig field ({sorted(_ENV_FIELDS)})")
        if isinstance(values, (str, bytes)) or not len(values):
            raise ValueError(f"sweep key {key!r} needs a non-empty list of values, got {values!r}")
    trials = []
    for combination in itertools.product(*grid.values()):
        rl, env = {}, {}
        for key, value in zip(grid, combination):
            (env if key.startswith("env.") else rl)[key.removeprefix("env.")] = value
        name = ",".join(f"{key}={value}" for key, value in zip(grid, combination)) or "base"
        run_dir = Path(base.run_dir).resolve() / name.replace("/", "_")
        trials.append((name, replace(base, **rl, env=base.env.replace(**env), run_dir=str(run_dir))))
    return trials


def _trial(task: tuple[str, RLConfig]) -> dict:
    name, config = task
    result = train_rl(config)
    row = {"trial": name, **result.safety, "model_path": str(result.model_path)}
    return {key: row[key] for key in ROW}


def _tune_trial(params: dict, trials: list) -> None:   # a Ray Tune function trainable
    from ray import tune

    tune.report(_trial(trials[params["trial"]]))


def sweep(base: RLConfig, grid: Mapping[str, Sequence], backend: Backend | None = None) -> list[dict]:
    """Train every trial of :func:`trial_configs` and write ``sweep.json``, ``sweep.md`` and the
    learning curves ``curves.png`` into ``base.run_dir``; returns one row per trial in the grid's order."""
    trials = trial_configs(base, grid)
    backend = backend or Backend()
    if backend.name == "ray":
        rows = _tune(trials, base, backend)
    elif base.n_envs > 1:   # a pool's workers are daemons, which cannot start a SubprocVecEnv's processes
        rows = [_trial(trial) for trial in trials]
    else:
        rows = list(parallel_map(_trial, trials, backend, initializer=init_torch_worker))
    folder = Path(base.run_dir)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps(rows, indent=1))
    (folder / "sweep.md").write_text(sweep_table(rows) + "\n")
    configurations: dict[str, list[str]] = {}
    for name, config in trials:
        label = ",".join(p for p in name.split(",") if not p.startswith("seed=")) or config.algorithm
        configurations.setdefault(label, []).append(config.run_dir)
    plot_learning_curves(configurations, base.total_timesteps, folder / "curves.png")
    return rows


def _tune(trials: list, base: RLConfig, backend: Backend) -> list[dict]:
    from ray import tune

    start_ray(backend)
    trainable = tune.with_resources(tune.with_parameters(_tune_trial, trials=trials), {"cpu": base.n_envs})
    tuner = tune.Tuner(trainable, param_space={"trial": tune.grid_search(list(range(len(trials))))},
                       run_config=tune.RunConfig(name="sweep", storage_path=str(Path(base.run_dir).resolve() /
                                                                                "tune"), verbose=0))
    results = tuner.fit()
    errors = [r.error for r in results if r.error is not None]
    if errors:
        raise RuntimeError(f"{len(errors)} of {len(trials)} sweep trials failed; the first: {errors[0]}")
    rows = {r.config["trial"]: {key: r.metrics[key] for key in ROW} for r in results}
    return [rows[i] for i in range(len(trials))]


def sweep_table(rows: Sequence[dict]) -> str:
    """The trials' training safety as a markdown table."""
    lines = ["| trial | steps | episodes | falls | successes | steps with cost |", "|" + "---|" * 6]
    lines += [f"| {r['trial']} | {r['steps']} | {r['episodes']} | {r['falls']} | {r['successes']} | "
              f"{r['cost_steps']} |" for r in rows]
    return "\n".join(lines)
