"""What :meth:`ClimbSim.readout <climb_env.sim.ClimbSim.readout>` measures: the body, the toes'
contacts and the joints after a control step.

Frames and units: see docs/ARCHITECTURE.md, Frames (world z up, SI units). Arrays per leg have
shape (6, ...) in the leg order ``LF, LM, LB, RF, RM, RB``; joint arrays are (6, 3) (coxa, femur,
tibia). Contact forces are the forces the wall exerts **on** each toe, in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyState:
    """Pose and velocity of the body (the base link, whose origin is the body frame's).

    Attributes:
        position: body origin in the world frame, (3,) [m].
        orientation: quaternion body->world, (x, y, z, w), (4,).
        rotation_body_to_world: the same as a rotation matrix, (3, 3).
        linear_velocity: velocity of the body origin in the world frame, (3,) [m/s].
        angular_velocity: angular velocity in the world frame, (3,) [rad/s].
    """

    position: np.ndarray
    orientation: np.ndarray
    rotation_body_to_world: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True)
class ToeContacts:
    """Contact forces the walls exert on the toes, summed per toe link, in the world frame.

    Read from the last substep's contact solve.

    Attributes:
        normal: normal force on each toe, (6, 3) [N]; along the wall's inward normal.
        friction: friction force on each toe, (6, 3) [N]; in the wall's plane.
        in_contact: whether each toe touches a wall, (6,) bool.
        points: contact point on the wall, weighted by normal force, (6, 3) [m]; NaN without contact.
        other_links: number of contact points between a wall and a non-toe link (leg or body).
    """

    normal: np.ndarray
    friction: np.ndarray
    in_contact: np.ndarray
    points: np.ndarray
    other_links: int

    @property
    def forces(self) -> np.ndarray:
        """Total contact force on each toe, normal + friction, (6, 3) [N]."""
        return self.normal + self.friction

    @property
    def normal_magnitude(self) -> np.ndarray:
        """Magnitude of each toe's normal force, (6,) [N]."""
        return np.linalg.norm(self.normal, axis=1)


@dataclass(frozen=True)
class Readout:
    """Everything :meth:`ClimbSim.readout` measures after a control step.

    Attributes:
        body: pose and velocity of the body.
        joint_angles: (6, 3) [rad].
        joint_velocities: (6, 3) [rad/s].
        toe_positions: centres of the toe spheres in the world frame, (6, 3) [m].
        contacts: the walls' forces on the toes during the last substep.
        peak_torque: largest |torque| of any servo over the last control step's substeps [N m].
        finite: whether the body position and angular velocity, the joint states, the toe
            positions and the contact forces are all finite (a blow-up shows in every one of them).
    """

    body: BodyState
    joint_angles: np.ndarray
    joint_velocities: np.ndarray
    toe_positions: np.ndarray
    contacts: ToeContacts
    peak_torque: float
    finite: bool

