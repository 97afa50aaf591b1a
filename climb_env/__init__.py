"""TwoWallClimb: the hexapod braced between two walls, simulated in PyBullet.

``import climb_env`` registers ``TwoWallClimb-v0`` with Gymnasium; every field of
:class:`EnvSettings` is a keyword::

    env = gymnasium.make("TwoWallClimb-v0", scenario="steps", slip_penalty=50.0)

The layers, each a subpackage whose ``__init__`` is its API:

* :mod:`climb_env.sim`: the PyBullet backend (:class:`ClimbSim`, its readout, walls and URDF);
* :mod:`climb_env.gait`: the gait executor (:class:`GaitController`, :class:`GaitTiming`);
* :mod:`climb_env.env`: the environment (:class:`TwoWallClimbEnv`, :class:`EnvSettings`, the
  action mapping, reward, cost and termination);
* :class:`SafetyFilter`, the shipped plans (:func:`shipped_plan`), and :mod:`climb_env.studies`
  (run from ``python -m climb_env``).
"""

from gymnasium.envs.registration import register, registry

MAX_EPISODE_STEPS = 10_000
"""Time limit of ``TwoWallClimb-v0`` [control steps]; the shipped plans end (success) well before
it at the default 30 Hz (the longest, the 12-round obstacle plan, takes 3,399 steps)."""

if "TwoWallClimb-v0" not in registry:
    register(id="TwoWallClimb-v0", entry_point="climb_env.env:TwoWallClimbEnv",
             max_episode_steps=MAX_EPISODE_STEPS)

from climb_env.env import (  # noqa: E402  (after registration, as gymnasium's own packages do)
    KNOWLEDGE,
    OBS_SIZE,
    REWARD_TERMS,
    ActionMapping,
    EnvSettings,
    Randomization,
    TwoWallClimbEnv,
)
from climb_env.errors import InvalidActionError, InvalidValueError  # noqa: E402
from climb_env.gait import Command, GaitController, GaitTiming, executed_plan  # noqa: E402
from climb_env.plan_store import make_plan, make_plans, shipped_plan  # noqa: E402
from climb_env.safety_filter import SafetyFilter  # noqa: E402
from climb_env.sim import ClimbSim  # noqa: E402

__all__ = [
    "KNOWLEDGE", "MAX_EPISODE_STEPS", "OBS_SIZE", "REWARD_TERMS", "ActionMapping", "ClimbSim", "Command",
    "EnvSettings", "GaitController", "GaitTiming", "InvalidActionError", "InvalidValueError",
    "Randomization", "SafetyFilter", "TwoWallClimbEnv", "executed_plan", "make_plan", "make_plans",
    "shipped_plan",
]
