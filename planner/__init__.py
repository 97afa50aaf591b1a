"""The two-step climbing planner of Lin et al.: the robot and its contact model, terrain, the
contact-force problems, the posture planner and ``plan_climb``. This module is the package's API;
docs/ARCHITECTURE.md maps the paper's equations and constraints to the functions.

Layers (each imports only those above it in this list): ``errors``, ``status``, ``legs``,
``parallel`` (where many tasks run: local processes or Ray);
``model`` (robot, rotations, stance, stiffness eq. 1-6, safety factors eq. 7-8) and ``terrain``;
``force`` (section IV-B) and ``posture`` (section IV-A), both on ``conic`` (Clarabel); ``gait``;
``climb`` (the two steps together); ``feasibility`` and ``plots``; ``__main__`` (the CLI).

The paper in the code (the whole table, with the sections and figures: docs/ARCHITECTURE.md):

* eq. 1 limb stiffness ``model.stiffness.limb_stiffness``; eq. 2 the servo gains
  ``HexapodParams.joint_stiffness``; eq. 3-6 the whole-body stiffness model
  ``stiffness.whole_body_stiffness``, ``wrench_maps``, ``toe_forces``, ``wall_deflections``,
  ``joint_targets`` (in force space ``force.rows.StanceMatrices.equilibrium``);
* eq. 7 ``model.safety.critical_friction``, ``friction_margin``; eq. 8 ``safety_factors``,
  ``stiffness.joint_torques``; eq. 9 ``model.rotation.linearized_rotation`` (the MICP's
  ``linearized_rotation_rows``);
* constraints A, B ``posture.formulation.variable_bounds``, ``step_rows``; C ``workspace_cones``;
  D ``region_choices``; E ``Hexapod.inverse_kinematics``; F ``limb_stiffness``; G, H the
  equilibrium rows of ``force.rows.ContactRows``; I, J, K ``ContactRows.fill`` in
  ``force.planner.ForcePlanner``.
"""

from planner.climb import ClimbPlan, PlanStatistics, Replan, plan_climb, replan_forces, replan_remaining
from planner.errors import (
    InvalidInputError,
    PlannerError,
    SolverUnavailableError,
    UnreachableError,
    checked_array,
)
from planner.feasibility import FeasibilityGrid, feasibility_grid
from planner.force import (
    DEFAULT_MIN_NORMAL_FORCE,
    DEFAULT_S_MU,
    PROJECTION_SOLVERS,
    ForcePlanner,
    ForceProjector,
    ForceResult,
    ForceSettings,
    ProjectionResult,
    StanceMatrices,
    equilibrium_matrix,
    project_forces,
)
from planner.gait import Instant, gait_instants
from planner.legs import LEFT_LEGS, LEG_NAMES, N_LEGS, RIGHT_LEGS, wall_of
from planner.model import (
    Hexapod,
    HexapodParams,
    SafetyFactors,
    Stance,
    contact_frames,
    critical_friction,
    friction_margin,
    joint_targets,
    joint_torques,
    linearized_rotation,
    rotation_matrix,
    rpy_from_rotation,
    safety_factors,
    skew,
    unit_normals,
)
from planner.parallel import (
    BACKENDS,
    Backend,
    add_backend_arguments,
    backend_from,
    parallel_map,
    ray_available,
    start_ray,
)
from planner.posture import (
    PosturePlan,
    PosturePlanner,
    PostureSettings,
    PostureWeights,
    StartPosture,
    StepBounds,
    nearest_footholds,
    nominal_stance,
    rounds_to_goal,
)
from planner.status import Status
from planner.suite import FAMILIES, Family, SuiteTerrain, terrain_suite
from planner.terrain import Box, ContactRegion, Terrain, scenarios

__all__ = [
    "add_backend_arguments", "BACKENDS", "Backend", "backend_from", "parallel_map", "ray_available",
    "start_ray",
    "DEFAULT_MIN_NORMAL_FORCE", "DEFAULT_S_MU", "PROJECTION_SOLVERS", "FAMILIES", "LEFT_LEGS",
    "LEG_NAMES", "N_LEGS",
    "RIGHT_LEGS", "Box", "checked_array", "ClimbPlan", "contact_frames", "ContactRegion",
    "critical_friction", "equilibrium_matrix", "Family", "feasibility_grid", "FeasibilityGrid",
    "ForcePlanner",
    "ForceProjector", "ForceResult", "ForceSettings", "friction_margin", "gait_instants", "Hexapod",
    "HexapodParams", "Instant", "InvalidInputError", "joint_targets", "joint_torques",
    "linearized_rotation", "nearest_footholds", "nominal_stance", "plan_climb", "PlannerError",
    "PlanStatistics", "PosturePlan", "PosturePlanner", "PostureSettings", "PostureWeights",
    "project_forces", "ProjectionResult", "Replan", "replan_forces", "replan_remaining", "rotation_matrix",
    "rounds_to_goal", "rpy_from_rotation", "StartPosture",
    "safety_factors", "SafetyFactors", "scenarios", "skew", "SolverUnavailableError", "Stance",
    "StanceMatrices", "Status", "StepBounds", "SuiteTerrain", "Terrain", "terrain_suite",
    "unit_normals", "UnreachableError", "wall_of",
]
