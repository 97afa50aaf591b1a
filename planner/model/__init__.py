"""The robot and its contact model (paper section II): the hexapod's parameters and kinematics,
rotations (eq. 9), a stance and its contact frames, the stiffness model (eq. 1-6) and the safety
factors (eq. 7-8)."""

from planner.model.robot import Hexapod, HexapodParams
from planner.model.rotation import (
    linearized_rotation,
    linearized_rotation_rows,
    rotation_entries,
    rotation_matrix,
    rotation_vector,
    rpy_from_rotation,
    skew,
)
from planner.model.safety import (
    SafetyFactors,
    check_forces,
    critical_friction,
    factors_of,
    friction_margin,
    safety_factors,
)
from planner.model.stance import Stance, contact_frames, unit_normals
from planner.model.stiffness import (
    joint_targets,
    joint_torques,
    limb_stiffness,
    servo_offsets,
    toe_forces,
    wall_deflections,
    whole_body_stiffness,
    wrench_maps,
)

__all__ = [
    "Hexapod", "HexapodParams", "SafetyFactors", "Stance", "check_forces", "contact_frames",
    "critical_friction", "factors_of", "friction_margin", "joint_targets", "joint_torques",
    "limb_stiffness", "linearized_rotation", "linearized_rotation_rows", "rotation_entries",
    "rotation_matrix", "rotation_vector", "rpy_from_rotation", "safety_factors", "servo_offsets", "skew",
    "toe_forces", "unit_normals", "wall_deflections",
    "whole_body_stiffness", "wrench_maps",
]
