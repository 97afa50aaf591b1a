"""The two-step climbing planner of Lin et al.: robot model, whole-body stiffness, safety factors,
the contact-force planner, the safety projection, terrain, the posture planner and plan_climb."""

from planner import scenarios
from planner.climb import ClimbPlan, plan_climb, replan_forces
from planner.errors import (
    InvalidInputError,
    PlannerError,
    SolverUnavailableError,
    UnreachableError,
    checked_array,
)
from planner.force import ForcePlanner, ForceResult
from planner.posture import PosturePlan, PosturePlanner
from planner.projection import ForceProjector, ProjectionResult, project_forces
from planner.robot import (
    LEFT_LEGS,
    LEG_NAMES,
    N_LEGS,
    RIGHT_LEGS,
    Hexapod,
    HexapodParams,
    linearized_rotation,
    rotation_matrix,
    skew,
)
from planner.safety import SafetyFactors, safety_factors
from planner.stance import Stance, contact_frames
from planner.terrain import Box, ContactRegion, Terrain

__all__ = [
    "LEFT_LEGS", "LEG_NAMES", "N_LEGS", "RIGHT_LEGS", "checked_array", "linearized_rotation",
    "rotation_matrix",
    "skew", "Box", "ClimbPlan", "ContactRegion", "PosturePlan", "PosturePlanner", "plan_climb",
    "replan_forces", "ForcePlanner", "ForceProjector", "ForceResult", "Hexapod",
    "HexapodParams", "InvalidInputError", "PlannerError", "ProjectionResult", "SafetyFactors",
    "SolverUnavailableError", "Stance", "Terrain", "UnreachableError", "contact_frames",
    "project_forces", "safety_factors", "scenarios",
]
