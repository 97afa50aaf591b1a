"""PPO and SAC from stable-baselines3 on ``TwoWallClimb-v0``, with or without the safety filter.

Training runs ``n_envs`` environments (``SubprocVecEnv`` for more than one), writes tensorboard logs
and checkpoints into the run folder, and counts what the filter promises to prevent: falls, and
steps with a safety violation (``info["cost"]``), reported at the end and logged as ``safety/*``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from tqdm.auto import tqdm

from agents.agent import algorithm_of
from agents.envs import EnvConfig, make_vec_env


def is_fall(info: dict, terminated: bool) -> bool:
    """Whether an episode ended because the robot fell (terminated, not a success, not the time limit)."""
    truncated = info.get("TimeLimit.truncated", False)
    return bool(terminated and not info.get("is_success", False) and not truncated)


class SafetyMonitor(BaseCallback):
    """Counts falls, episodes, steps with cost and filter corrections during training.

    The totals are in :attr:`totals` and logged to tensorboard under ``safety/``; every finished
    episode is in :attr:`episode_log` as (environment steps so far, success, fall), the data of a
    learning curve (:mod:`agents.curves`).
    """

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.totals = {"steps": 0, "episodes": 0, "falls": 0, "successes": 0, "cost_steps": 0,
                       "filter_infeasible_steps": 0, "filter_correction_sum": 0.0}
        self.fall_reasons: dict[str, int] = {}
        self.episode_log: list[tuple[int, bool, bool]] = []

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        totals = self.totals
        for info, done in zip(infos, dones):
            totals["steps"] += 1
            totals["cost_steps"] += int(info.get("cost", 0.0) > 0)
            if "filter_feasible" in info:
                totals["filter_infeasible_steps"] += int(not info["filter_feasible"])
                totals["filter_correction_sum"] += float(info.get("filter_correction", 0.0))
            if done:
                totals["episodes"] += 1
                totals["successes"] += int(bool(info.get("is_success", False)))
                self.episode_log.append((totals["steps"], bool(info.get("is_success", False)),
                                         is_fall(info, True)))
                if is_fall(info, True):
                    totals["falls"] += 1
                    reason = str(info.get("termination_reason", "unknown"))
                    self.fall_reasons[reason] = self.fall_reasons.get(reason, 0) + 1
        for key in ("episodes", "falls", "successes", "cost_steps", "filter_infeasible_steps"):
            self.logger.record(f"safety/{key}", totals[key])
        return True

    def report(self) -> dict:
        totals = dict(self.totals)
        steps = max(totals["steps"], 1)
        totals["mean_filter_correction"] = totals.pop("filter_correction_sum") / steps
        totals["fall_reasons"] = dict(self.fall_reasons)
        totals["episode_log"] = [list(entry) for entry in self.episode_log]
        return totals


@dataclass(frozen=True)
class RLConfig:
    """An RL training run.

    Attributes:
        algorithm: "ppo" or "sac".
        env: the environment (scenario, safety filter on/off, ...).
        total_timesteps: environment steps over all environments.
        seed: seed of the model and of the environments (``seed, seed + 1, ...``).
        n_envs: parallel environments (SubprocVecEnv above one).
        run_dir: folder for the model, checkpoints, tensorboard logs and the safety report.
        checkpoint_every: save a checkpoint every this many environment steps (0: none).
        init_from: a saved PPO model to start from (e.g. behaviour cloning's); PPO only.
        learning_rate: step size, None for the algorithm's default.
        n_steps: PPO rollout length per environment.
        batch_size: minibatch size (PPO) or sample batch (SAC).
        net_arch: hidden layer sizes (ignored with init_from, which keeps its network).
        progress_bar: show a progress bar.
    """

    algorithm: str = "ppo"
    env: EnvConfig = field(default_factory=EnvConfig)
    total_timesteps: int = 10_000
    seed: int = 0
    n_envs: int = 1
    run_dir: str = "runs/train"
    checkpoint_every: int = 5_000
    init_from: str | None = None
    learning_rate: float | None = None
    n_steps: int = 512
    batch_size: int = 64
    net_arch: tuple[int, ...] = (256, 256)
    progress_bar: bool = False

    def __post_init__(self) -> None:
        if self.algorithm not in ("ppo", "sac"):
            raise ValueError(f"RLConfig.algorithm must be 'ppo' or 'sac', got {self.algorithm!r}")
        if self.total_timesteps < 1 or self.n_envs < 1:
            raise ValueError(f"RLConfig: total_timesteps and n_envs must be positive, got {self}")
        if self.init_from is not None and self.algorithm != "ppo":
            raise ValueError("RLConfig.init_from: only PPO can start from a BC/DAgger policy (a PPO model)")


@dataclass(frozen=True)
class TrainResult:
    """What a training run produced.

    Attributes:
        model: the trained model.
        model_path: where it was saved (.zip).
        safety: falls, episodes, steps with cost and filter statistics during training.
    """

    model: BaseAlgorithm
    model_path: Path
    safety: dict


class ProgressBar(BaseCallback):
    """A tqdm bar over the environment steps (SB3's own needs ``rich``, which we do not install)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, desc="training", unit="step")

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def _new_model(config: RLConfig, env, tensorboard_log: str) -> BaseAlgorithm:
    policy_kwargs = {"net_arch": list(config.net_arch)}
    common = {"seed": config.seed, "device": "cpu", "verbose": 0, "tensorboard_log": tensorboard_log,
              "policy_kwargs": policy_kwargs, "batch_size": config.batch_size}
    if config.learning_rate is not None:
        common["learning_rate"] = config.learning_rate
    if config.algorithm == "ppo":
        return PPO("MlpPolicy", env, n_steps=config.n_steps, **common)
    return SAC("MlpPolicy", env, buffer_size=min(200_000, max(config.total_timesteps, 1_000)),
               learning_starts=min(1_000, config.total_timesteps // 4), **common)


def train_rl(config: RLConfig) -> TrainResult:
    """Train PPO or SAC as ``config`` says; the model is saved as ``run_dir/model.zip``."""
    run_dir = Path(config.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    tensorboard_log = str(run_dir / "tensorboard")
    env = make_vec_env(config.env, config.n_envs, config.seed)
    try:
        if config.init_from is not None:
            if algorithm_of(config.init_from) is not PPO:
                raise ValueError(f"init_from={config.init_from} is not a PPO model")
            custom = {"n_steps": config.n_steps, "batch_size": config.batch_size, "seed": config.seed}
            if config.learning_rate is not None:
                custom["learning_rate"] = config.learning_rate
            model = PPO.load(config.init_from, env=env, device="cpu", tensorboard_log=tensorboard_log,
                             custom_objects=custom)
        else:
            model = _new_model(config, env, tensorboard_log)
        monitor = SafetyMonitor()
        callbacks: list[BaseCallback] = [monitor]
        if config.progress_bar:
            callbacks.append(ProgressBar(config.total_timesteps))
        if config.checkpoint_every > 0:
            callbacks.append(CheckpointCallback(max(config.checkpoint_every // config.n_envs, 1),
                                                str(run_dir / "checkpoints"), name_prefix=config.algorithm))
        name = config.algorithm + ("_filter" if config.env.safety_filter else "")
        model.learn(config.total_timesteps, callback=CallbackList(callbacks), tb_log_name=name,
                    progress_bar=False)
        model_path = run_dir / "model.zip"
        model.save(model_path)
        safety = monitor.report()
        summary = {"config": _jsonable(asdict(config)), "training_safety": safety}
        (run_dir / "training.json").write_text(json.dumps(summary, indent=2))
    finally:
        env.close()
    return TrainResult(model, model_path, safety)


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    return value
