"""TwoWallClimb: the hexapod braced between two walls, simulated in PyBullet.

``import climb_env`` registers ``TwoWallClimb-v0`` with Gymnasium::

    env = gymnasium.make("TwoWallClimb-v0", scenario="steps")

See :mod:`climb_env.env` for the spaces, the reward and the keywords.
"""

from gymnasium.envs.registration import register, registry

MAX_EPISODE_STEPS = 10_000
"""Time limit of ``TwoWallClimb-v0`` [control steps]; the shipped plans end (success) well before
it at the default 30 Hz (the longest, the 8-round obstacle plan, takes 2,271 steps)."""

if "TwoWallClimb-v0" not in registry:
    register(id="TwoWallClimb-v0", entry_point="climb_env.env:TwoWallClimbEnv",
             max_episode_steps=MAX_EPISODE_STEPS)

from climb_env.safety_filter import SafetyFilter  # noqa: E402  (after registration: it imports the env)

__all__ = ["MAX_EPISODE_STEPS", "SafetyFilter"]
