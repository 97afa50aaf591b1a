"""``TwoWallClimb-v0``: the environment, its settings, action mapping and reward."""

from climb_env.env.two_wall_climb import (
    EXPERT_MIN_NORMAL_FORCE,
    NORMAL_FORCE_RANGE,
    OBS_SIZE,
    SLIP_LOAD,
    TANGENT_FORCE_MAX,
    Randomization,
    TwoWallClimbEnv,
)

__all__ = ["EXPERT_MIN_NORMAL_FORCE", "NORMAL_FORCE_RANGE", "OBS_SIZE", "SLIP_LOAD", "TANGENT_FORCE_MAX",
           "Randomization", "TwoWallClimbEnv"]
