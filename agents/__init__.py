"""Agents on TwoWallClimb-v0 and their evaluation: the planner (expert), behaviour cloning, DAgger, PPO, SAC.

Every agent answers ``predict(observation, deterministic=True) -> action``.
"""

from agents.agent import Agent, ModelAgent, RandomAgent, algorithm_of
from agents.bc import BCConfig, NormalizedExtractor, train_bc
from agents.comparison import PRESETS, Budget, Preset, Row, run_comparison
from agents.dagger import DAggerConfig, train_dagger
from agents.demonstrations import Demonstrations, record
from agents.envs import EnvConfig, make_env, make_vec_env
from agents.evaluation import (
    EpisodeMetrics,
    EvaluationResult,
    EvaluationSummary,
    comparison_table,
    evaluate,
    plot_comparison,
    write_report,
)
from agents.planner_agent import PlannerAgent
from agents.rl import RLConfig, SafetyMonitor, TrainResult, train_rl
from agents.sweep import sweep, sweep_table, trial_configs

__all__ = [
    "PRESETS", "Agent", "BCConfig", "Budget", "DAggerConfig", "Demonstrations", "EnvConfig",
    "EpisodeMetrics", "EvaluationResult", "EvaluationSummary", "ModelAgent", "NormalizedExtractor",
    "PlannerAgent", "Preset", "RLConfig", "RandomAgent", "Row", "SafetyMonitor", "TrainResult",
    "algorithm_of", "comparison_table", "evaluate", "make_env", "make_vec_env", "plot_comparison", "record",
    "run_comparison", "sweep", "sweep_table", "train_bc", "train_dagger", "train_rl", "trial_configs",
    "write_report",
]
