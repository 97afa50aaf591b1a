"""The posture planner (paper section IV-A): M rounds of body pose and toe positions to a goal.

The problem is one :class:`Formulation` (variables, constraints A-D, leg clearance, cost); each
backend solves it (SCIP, the own branch-and-bound, Gurobi, the NLP with exact rotations) and
returns a :class:`PosturePlan`; :class:`PosturePlanner` with its :class:`PostureSettings` picks
the backend.
"""

from planner.posture.footholds import Footholds, nearest_footholds, nominal_stance
from planner.posture.formulation import (
    COM,
    ROUND_SIZE,
    RPY,
    TOES,
    Formulation,
    PostureWeights,
    StartPosture,
    StepBounds,
    rounds_to_goal,
)
from planner.posture.planner import METHODS, SOLVERS, PosturePlanner, PostureSettings
from planner.posture.result import PosturePlan

__all__ = [
    "COM", "Footholds", "Formulation", "METHODS", "PosturePlan", "PosturePlanner", "PostureSettings",
    "PostureWeights", "ROUND_SIZE", "RPY", "SOLVERS", "StartPosture", "StepBounds", "TOES",
    "nearest_footholds", "nominal_stance", "rounds_to_goal",
]
