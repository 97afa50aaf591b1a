"""The gait executor: a plan's schedule of control steps, the servo targets at each of them, and the
footholds as executed."""

from climb_env.gait.controller import PHASES, SWING_PHASES, Command, GaitController, GaitTiming, Segment
from climb_env.gait.footholds import FOOTHOLD_MARGIN, MeasuredFootholds, executed_plan
from climb_env.gait.tracking import ForceTracking
from climb_env.gait.turn import TurnFilter

__all__ = ["FOOTHOLD_MARGIN", "PHASES", "SWING_PHASES", "Command", "ForceTracking", "GaitController",
           "GaitTiming", "MeasuredFootholds", "Segment", "TurnFilter", "executed_plan"]
