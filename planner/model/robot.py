"""The hexapod: its parameters (paper Table I) and per-leg kinematics.

Frames (docs/ARCHITECTURE.md, Conventions): world z up, walls roughly normal to ±x, the robot
climbs +z, forward is +y. The body frame has its origin at the centre of mass, x toward the right
wall, y forward, z up. Leg order everywhere: ``LF, LM, LB, RF, RM, RB`` (:mod:`planner.legs`).

Each leg has three joints: coxa yaw about the body z axis at the hip, then femur pitch and tibia
pitch about a horizontal axis, both in the leg's vertical plane. In that plane, with
``rho`` the horizontal distance from the coxa axis and ``h`` the height below/above the hip::

    rho = l_coxa + l_femur cos(q2) + l_tibia cos(q2 + q3)
    h   =          l_femur sin(q2) + l_tibia sin(q2 + q3)

IK takes the knee-up branch (q3 < 0: the femur rises, the tibia comes down to the wall). The limb
stiffness of eq. 1 is :func:`planner.model.stiffness.limb_stiffness` of these Jacobians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.errors import InvalidInputError, UnreachableError, checked_array
from planner.legs import LEG_NAMES, N_LEGS
from planner.model.stiffness import limb_stiffness


def _default_mount_yaw() -> tuple[float, ...]:
    # Hips on a regular hexagon: LF, LM, LB at 120, 180, 240 deg; RF, RM, RB at 60, 0, -60 deg.
    return tuple(np.deg2rad([120.0, 180.0, 240.0, 60.0, 0.0, -60.0]))


def _default_workspace_yaw() -> tuple[float, ...]:
    # The corner legs' workspace centres are yawed toward their wall, or they could not span a
    # 1.23 m gap from a 0.2 m hexagon (docs/ARCHITECTURE.md, Choices the paper leaves open).
    return tuple(np.deg2rad([165.0, 180.0, 195.0, 15.0, 0.0, -15.0]))


@dataclass(frozen=True)
class HexapodParams:
    """Every physical parameter of the robot, shared by the planner and the simulator.

    Table I of the paper gives the link lengths, mass and torque limit; the rest are choices the
    paper leaves open (docs/ARCHITECTURE.md, Choices the paper leaves open), documented here as
    defaults.
    """

    coxa_length: float = 0.057
    """Coxa link, hip yaw axis to femur pitch axis [m] (Table I)."""
    femur_length: float = 0.195
    """Femur link [m] (Table I)."""
    tibia_length: float = 0.375
    """Tibia link, knee to toe centre [m] (Table I)."""
    mass: float = 10.3
    """Total mass of the robot [kg] (Table I)."""
    leg_mass: float = 0.3
    """Mass of one leg [kg]; the body carries the rest (8.5 kg by default)."""
    tau_max: float = 26.0
    """Maximum joint torque, the same for every joint [N m] (Table I)."""
    hip_radius: float = 0.2
    """Radius of the hexagon on which the hips (coxa axes) sit [m]."""
    mount_yaw: tuple[float, ...] = field(default_factory=_default_mount_yaw)
    """Yaw of each hip on the hexagon, and the direction q1 = 0 points to, shape (6,) [rad]."""
    joint_stiffness: tuple[float, float, float] = (100.0, 100.0, 100.0)
    """Servo P gain of coxa, femur and tibia, the ``k`` of eq. 1 [N m/rad]."""
    joint_damping: float = 1.0
    """Servo D gain used by the simulator [N m s/rad]."""
    rotor_inertia: float = 0.005
    """Simulator only: each servo's rotor inertia reflected through its gearbox (the armature), about
    the joint axis [kg m^2], added to the link the joint drives. A geared servo's rotor outweighs
    these light links; without it a stretched, unloaded leg has a femur-tibia mode so light that
    the explicit PD loop at 1/240 s goes unstable (torques alternating in sign and growing to the
    limit within a control step)."""
    coxa_limit: float = np.deg2rad(80.0)
    """Coxa yaw range is [-coxa_limit, coxa_limit] around the mount direction [rad]."""
    femur_limits: tuple[float, float] = (np.deg2rad(-120.0), np.deg2rad(135.0))
    """Femur pitch range [rad], 0 = horizontal, positive up."""
    tibia_limits: tuple[float, float] = (np.deg2rad(-170.0), np.deg2rad(-5.0))
    """Tibia pitch range relative to the femur [rad]; negative bends the knee up."""
    workspace_yaw: tuple[float, ...] = field(default_factory=_default_workspace_yaw)
    """Direction from each hip to the centre of its workspace ball, shape (6,) [rad]."""
    workspace_height: float = -0.10
    """Height of the workspace ball centres relative to the hip plane [m]."""
    workspace_margin: float = 0.02
    """Distance kept from full stretch and full fold when sizing the workspace ball [m]."""
    gravity: float = 9.81
    """Gravitational acceleration [m/s^2]."""
    body_thickness: float = 0.06
    """Thickness of the body plate [m] (the simulator's shape; the posture planner's clearance)."""
    link_radius: float = 0.02
    """Radius of the leg link capsules [m] (the simulator's shape; the posture planner's clearance)."""
    toe_radius: float = 0.015
    """Radius of the toe sphere [m] (the simulator's shape; the posture planner's clearance)."""
    toe_mass_fraction: float = 0.05
    """Share of each leg's mass in its toe; the rest is split over coxa, femur and tibia in
    proportion to their lengths, each link's mass at its middle (:meth:`link_masses`)."""

    def __post_init__(self) -> None:
        positive = ("coxa_length", "femur_length", "tibia_length", "mass", "tau_max",
                    "hip_radius", "gravity")
        for name in positive:
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InvalidInputError(f"HexapodParams.{name} must be positive, got {value}")
        if not 0 <= 6 * self.leg_mass < self.mass:
            raise InvalidInputError(
                f"6 * leg_mass ({6 * self.leg_mass} kg) must be below the total mass ({self.mass} kg)")
        for name in ("mount_yaw", "workspace_yaw"):
            if np.shape(getattr(self, name)) != (N_LEGS,):
                raise InvalidInputError(f"HexapodParams.{name} must have 6 entries, one per leg")
        if not 0 <= self.toe_mass_fraction < 1:
            raise InvalidInputError(f"HexapodParams.toe_mass_fraction must be in [0, 1), got "
                                    f"{self.toe_mass_fraction}")
        if not np.isfinite(self.rotor_inertia) or self.rotor_inertia < 0:
            raise InvalidInputError(
                f"HexapodParams.rotor_inertia must be >= 0 [kg m^2], got {self.rotor_inertia}")
        if np.shape(self.joint_stiffness) != (3,) or min(self.joint_stiffness) <= 0:
            raise InvalidInputError("joint_stiffness must be three positive gains [N m/rad]")
        if self.workspace_radius <= 0:
            raise InvalidInputError("workspace_margin leaves no workspace: reduce it")

    @property
    def body_mass(self) -> float:
        """Mass of the body without legs [kg]."""
        return self.mass - 6 * self.leg_mass

    def link_masses(self) -> tuple[float, float, float, float]:
        """Masses of one leg's coxa, femur, tibia and toe [kg]: the toe carries
        ``toe_mass_fraction`` of the leg, the links the rest in proportion to their lengths."""
        toe = self.toe_mass_fraction * self.leg_mass
        lengths = (self.coxa_length, self.femur_length, self.tibia_length)
        coxa, femur, tibia = ((self.leg_mass - toe) * length / sum(lengths) for length in lengths)
        return coxa, femur, tibia, toe

    @property
    def weight(self) -> float:
        """m g, the robot's weight [N]."""
        return self.mass * self.gravity

    @property
    def reach_min(self) -> float:
        """Smallest distance from the femur axis to the toe that keeps the margin [m]."""
        return abs(self.tibia_length - self.femur_length) + self.workspace_margin

    @property
    def reach_max(self) -> float:
        """Largest distance from the femur axis to the toe that keeps the margin [m]."""
        return self.femur_length + self.tibia_length - self.workspace_margin

    @property
    def workspace_radius(self) -> float:
        """Radius of the workspace ball (constraint C), derived from the leg's reach [m].

        The ball sits in the leg's plane at distance ``(reach_min + reach_max) / 2`` from the
        femur axis, so every point in it is reachable (the reachable set is the annulus between
        reach_min and reach_max swept around the coxa axis).
        """
        return (self.reach_max - self.reach_min) / 2

    def hip_positions(self) -> np.ndarray:
        """Hip (coxa axis) positions in the body frame, shape (6, 3) [m]."""
        yaw = np.asarray(self.mount_yaw)
        return self.hip_radius * np.stack([np.cos(yaw), np.sin(yaw), np.zeros(6)], axis=1)

    def workspace_centers(self) -> np.ndarray:
        """Centres of the workspace balls in the body frame, the ``v_i`` of constraint C, (6, 3) [m]."""
        distance = (self.reach_min + self.reach_max) / 2
        height = self.workspace_height
        if abs(height) >= distance:
            raise InvalidInputError("workspace_height is beyond the leg's reach")
        rho = self.coxa_length + np.sqrt(distance**2 - height**2)
        yaw = np.asarray(self.workspace_yaw)
        offset = np.stack([rho * np.cos(yaw), rho * np.sin(yaw), np.full(6, height)], axis=1)
        return self.hip_positions() + offset


def _check_leg(leg: int) -> None:
    if not (isinstance(leg, (int, np.integer)) and 0 <= leg < N_LEGS):
        raise InvalidInputError(f"leg must be an index 0..5 in the order {LEG_NAMES}, got {leg!r}")


class Hexapod:
    """Kinematics and limb stiffness of the hexapod described by a :class:`HexapodParams`.

    Methods take one leg index and work in the body frame unless a ``rotation_body_to_world``
    is given, in which case vectors are in a frame rotated by it (positions stay relative to
    the body origin: add the COM position yourself).
    """

    def __init__(self, params: HexapodParams | None = None) -> None:
        self.params = params if params is not None else HexapodParams()
        self._hips = self.params.hip_positions()
        self._mount_yaw = np.asarray(self.params.mount_yaw, dtype=float)
        p = self.params
        self._lower = np.array([-p.coxa_limit, p.femur_limits[0], p.tibia_limits[0]], dtype=float)
        self._upper = np.array([p.coxa_limit, p.femur_limits[1], p.tibia_limits[1]], dtype=float)

    # --- forward kinematics -------------------------------------------------------------

    def _planar(self, q: np.ndarray) -> tuple[float, float]:
        """(rho, h): the toe in the leg's vertical plane, from the coxa axis [m]."""
        p = self.params
        rho = p.coxa_length + p.femur_length * np.cos(q[1]) + p.tibia_length * np.cos(q[1] + q[2])
        height = p.femur_length * np.sin(q[1]) + p.tibia_length * np.sin(q[1] + q[2])
        return rho, height

    def forward_kinematics(self, leg: int, q, rotation_body_to_world=None) -> np.ndarray:
        """Toe position relative to the body origin, shape (3,) [m], for joint angles q (3,) [rad]."""
        _check_leg(leg)
        q = checked_array(q, (3,), "q")
        rho, height = self._planar(q)
        phi = self.params.mount_yaw[leg] + q[0]
        toe = self._hips[leg] + np.array([rho * np.cos(phi), rho * np.sin(phi), height])
        return toe if rotation_body_to_world is None else np.asarray(rotation_body_to_world) @ toe

    def jacobian(self, leg: int, q, rotation_body_to_world=None) -> np.ndarray:
        """d(toe position)/dq of one leg, shape (3, 3) [m/rad]; column j is joint j's motion."""
        _check_leg(leg)
        q = checked_array(q, (3,), "q")
        jac = self.leg_jacobians([leg], q[None])[0]
        return jac if rotation_body_to_world is None else np.asarray(rotation_body_to_world) @ jac

    def jacobians(self, joint_angles, rotation_body_to_world=None) -> np.ndarray:
        """Jacobians of all six legs at once, shape (6, 3, 3) [m/rad], for joint angles (6, 3) [rad]."""
        q = checked_array(joint_angles, (N_LEGS, 3), "joint_angles")
        jac = self.leg_jacobians(range(N_LEGS), q)
        return jac if rotation_body_to_world is None else np.asarray(rotation_body_to_world) @ jac

    def leg_jacobians(self, legs, joint_angles: np.ndarray) -> np.ndarray:
        """Body-frame Jacobians of the legs ``legs`` (n indices) at their joint angles (n, 3) [rad],
        (n, 3, 3) [m/rad], without checking the inputs: for validated data on hot paths (a
        :class:`~planner.model.stance.Stance`'s legs in every force-planner and filter call)."""
        p = self.params
        return _point_jacobians(self._mount_yaw[np.asarray(legs, dtype=int)], joint_angles,
                                p.coxa_length, p.femur_length, p.tibia_length)

    def gravity_torques(self, joint_angles, rotation_body_to_world=None) -> np.ndarray:
        """The joint torques the weight of each leg's own links produces, (6, 3) [N m], at joint
        angles (6, 3) [rad] and body orientation ``rotation_body_to_world`` (default level).

        Each link's mass (:meth:`HexapodParams.link_masses`) sits at its middle, the toe's at the
        toe. A servo holding a leg still against a toe force ``f`` must exert
        ``-(J^T f + gravity_torques)``: the force planner's model treats the legs as massless
        (their mass is in the robot's, at the centre of mass), so the set-points add this term.
        """
        q = checked_array(joint_angles, (N_LEGS, 3), "joint_angles")
        p = self.params
        rotation = np.eye(3) if rotation_body_to_world is None else np.asarray(rotation_body_to_world)
        gravity = rotation.T @ np.array([0.0, 0.0, -p.gravity])  # in the body frame
        l_c, l_f, l_t = p.coxa_length, p.femur_length, p.tibia_length
        points = ((l_c / 2, 0.0, 0.0), (l_c, l_f / 2, 0.0), (l_c, l_f, l_t / 2), (l_c, l_f, l_t))
        torques = np.zeros((N_LEGS, 3))
        for (a, b, c), mass in zip(points, p.link_masses()):
            jac = _point_jacobians(self._mount_yaw, q, a, b, c)
            torques += mass * np.einsum("nji,j->ni", jac, gravity)
        return torques

    def limb_stiffnesses(self, joint_angles, rotation_body_to_world=None) -> np.ndarray:
        """Limb stiffness of all six legs (eq. 1, :func:`~planner.model.stiffness.limb_stiffness`),
        shape (6, 3, 3) [N/m], for joint angles (6, 3) [rad]."""
        jac = self.jacobians(joint_angles, rotation_body_to_world)
        return limb_stiffness(jac, self.params.joint_stiffness, legs=range(N_LEGS))

    # --- inverse kinematics -------------------------------------------------------------

    def inverse_kinematics(self, leg: int, toe, rotation_body_to_world=None) -> np.ndarray:
        """Joint angles (3,) [rad] that put the toe at ``toe`` (3,) [m] relative to the body origin.

        Raises :class:`UnreachableError`, saying by how much, when the target is out of reach or
        outside the joint limits.
        """
        _check_leg(leg)
        toe = checked_array(toe, (3,), "toe")
        if rotation_body_to_world is not None:
            toe = np.asarray(rotation_body_to_world).T @ toe
        return self._leg_angles([leg], toe[None])[0]

    def inverse_kinematics_legs(self, toes, rotation_body_to_world=None, legs=None) -> np.ndarray:
        """Joint angles (n, 3) [rad] of ``legs`` (default all six) that put their toes at ``toes``
        (n, 3) [m] relative to the body origin: :meth:`inverse_kinematics` for several legs at
        once (one rotation, one pass of array operations: the gait executor calls it every step).

        Raises :class:`UnreachableError` for the first leg out of reach.
        """
        legs = list(range(N_LEGS)) if legs is None else [int(leg) for leg in legs]
        for leg in legs:
            _check_leg(leg)
        toes = checked_array(toes, (len(legs), 3), "toes")
        if rotation_body_to_world is not None:
            toes = toes @ np.asarray(rotation_body_to_world)   # each row R^T t
        return self._leg_angles(legs, toes)

    def _leg_angles(self, legs: list[int], toes: np.ndarray) -> np.ndarray:
        """The closed-form IK of ``legs`` for their body-frame toes (n, 3) relative to the body
        origin, (n, 3) [rad]; raises :class:`UnreachableError` for the first leg out of reach or
        beyond a joint limit. numpy's arctan2, hypot and arccos, Python's float power and math's
        sin and cos: the other choices differ in the last bit, and the simulated climbs follow the
        angles bit for bit (the climbs of 2026-12-19 and before were made with these)."""
        p = self.params
        d = toes - self._hips[legs]
        dx, dy, height = d[:, 0], d[:, 1], d[:, 2]
        q1 = _wrap(np.arctan2(dy, dx) - self._mount_yaw[legs])
        rho = np.hypot(dx, dy) - p.coxa_length
        reach = np.hypot(rho, height)
        cos_knee = ((np.array([r**2 for r in reach.tolist()]) - p.femur_length**2 - p.tibia_length**2)
                    / (2 * p.femur_length * p.tibia_length))
        q3 = -np.arccos(np.minimum(1.0, np.maximum(-1.0, cos_knee)))
        sin3, cos3 = np.array([[math.sin(v), math.cos(v)] for v in q3.tolist()]).reshape(-1, 2).T
        q2 = (np.arctan2(height, rho)
              - np.arctan2(p.tibia_length * sin3, p.femur_length + p.tibia_length * cos3))
        q = np.stack([q1, _wrap(q2), q3], axis=1)
        far, near = self._reach_range()
        in_limits = np.all((self._lower - 1e-9 <= q) & (q <= self._upper + 1e-9), axis=1)
        within = (reach <= far) & (reach >= near) & in_limits
        if not within.all():
            k = int(np.flatnonzero(~within)[0])
            raise self._unreachable(legs[k], toes[k], float(reach[k]), q[k])
        return q

    def _reach_range(self) -> tuple[float, float]:
        """The toe's (largest, least) distance from the femur axis [m]."""
        p = self.params
        return p.femur_length + p.tibia_length, abs(p.tibia_length - p.femur_length)

    def _unreachable(self, leg: int, toe: np.ndarray, reach: float, q: np.ndarray) -> UnreachableError:
        """Why ``toe`` (body frame) is out of ``leg``'s reach (``reach`` from the femur axis [m]) or
        its IK angles ``q`` (3,) beyond the joint limits, and what to change."""
        far, near = self._reach_range()
        if not near <= reach <= far:
            return UnreachableError(
                leg, toe, f"is {reach:.4f} m from the femur axis, outside the leg's reach "
                f"[{near:.3f}, {far:.3f}] m; move the target closer to the hip or the body closer to "
                "the wall")
        for joint, (angle, low, high) in enumerate(zip(q.tolist(), self._lower, self._upper)):
            if not low - 1e-9 <= angle <= high + 1e-9:
                joint_name = ("coxa", "femur", "tibia")[joint]
                return UnreachableError(
                    leg, toe, f"needs the {joint_name} angle {np.rad2deg(angle):.1f} deg, outside its "
                    f"limits [{np.rad2deg(low):.1f}, {np.rad2deg(high):.1f}] deg")
        return UnreachableError(leg, toe, f"has no finite joint angles (reach {reach} m, angles {q})")

    def is_reachable(self, leg: int, toe, rotation_body_to_world=None) -> bool:
        """Whether IK has a solution within the joint limits."""
        try:
            self.inverse_kinematics(leg, toe, rotation_body_to_world)
        except UnreachableError:
            return False
        return True



def _point_jacobians(mount_yaw: np.ndarray, q: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """d(point)/dq, body frame, (n, 3, 3) [m/rad], of the point ``a`` along each leg's coxa, ``b``
    along its femur and ``c`` along its tibia (the toe: the three link lengths), for legs mounted
    at ``mount_yaw`` (n,) with joint angles ``q`` (n, 3) [rad]."""
    # Plain Python over at most six legs: numpy's per-call cost dominates at this size, and this
    # runs in every force-planner and safety-filter call.
    rows = []
    for yaw, (q1, q2, q3) in zip(mount_yaw.tolist(), q.tolist()):
        c2, s2 = math.cos(q2), math.sin(q2)
        c23, s23 = math.cos(q2 + q3), math.sin(q2 + q3)
        cphi, sphi = math.cos(yaw + q1), math.sin(yaw + q1)
        rho = a + b * c2 + c * c23
        d_rho_d3 = -c * s23
        d_rho_d2 = d_rho_d3 - b * s2
        d_h_d3 = c * c23
        rows.append([-rho * sphi, d_rho_d2 * cphi, d_rho_d3 * cphi,
                     rho * cphi, d_rho_d2 * sphi, d_rho_d3 * sphi,
                     0.0, d_h_d3 + b * c2, d_h_d3])
    return np.array(rows).reshape(-1, 3, 3)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-pi, pi) [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi
