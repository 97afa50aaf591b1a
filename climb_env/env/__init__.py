"""``TwoWallClimb-v0``: the environment, its settings, its action mapping and its reward, cost and
termination (pure functions of what a step measured)."""

from climb_env.env.actions import ACTION_SIZE, ActionMapping
from climb_env.env.rewards import (
    ComPath,
    effort_term,
    loaded_legs,
    measured_safety_factors,
    progress_term,
    slip_term,
    step_cost,
    termination_reason,
    tilt_angle,
    torque_excess,
    torque_term,
)
from climb_env.env.settings import KNOWLEDGE, EnvSettings, Randomization
from climb_env.env.slip import SlipTracker
from climb_env.env.two_wall_climb import OBS_SIZE, REWARD_TERMS, TwoWallClimbEnv

__all__ = [
    "ACTION_SIZE", "KNOWLEDGE", "OBS_SIZE", "REWARD_TERMS", "ActionMapping", "ComPath", "EnvSettings",
    "Randomization", "SlipTracker", "TwoWallClimbEnv", "effort_term", "loaded_legs",
    "measured_safety_factors", "progress_term", "slip_term", "step_cost", "termination_reason",
    "tilt_angle", "torque_excess", "torque_term",
]
