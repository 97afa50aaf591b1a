"""The gait executor: a plan's schedule of control steps and the servo targets at each."""

from climb_env.gait.controller import PHASES, SWING_PHASES, Command, GaitController, GaitTiming, Segment

__all__ = ["PHASES", "SWING_PHASES", "Command", "GaitController", "GaitTiming", "Segment"]
