"""The robot's URDF, generated from :class:`planner.HexapodParams`.

The simulated robot and the planned robot are the same object: every length, mass, limit and the
hip mounting come from the dataclass, so they cannot drift apart. The kinematics match
``planner.Hexapod`` exactly:

- ``body`` is the base link; its frame is the planner's body frame (origin at the body's centre of
  mass, x toward the right wall, y forward, z up). Its collision shape is a flat cylinder of radius
  ``hip_radius`` and height ``body_thickness``.
- per leg ``L`` in ``LF, LM, LB, RF, RM, RB``:

  ``L_coxa_joint``  revolute about z, at the hip, yawed by ``mount_yaw`` (q1 = 0 points outward);
  ``L_femur_joint`` revolute, ``coxa_length`` along the coxa, axis -y so that q2 > 0 lifts the femur;
  ``L_tibia_joint`` revolute, ``femur_length`` along the femur, axis -y (q3 < 0 bends the knee up);
  ``L_toe_joint``   fixed, ``tibia_length`` along the tibia: the toe sphere's centre is the
  planner's toe point.

Each leg's mass ``leg_mass`` is split as :meth:`planner.HexapodParams.link_masses` says: a share
``toe_mass_fraction`` for the toe and the rest over
the coxa, femur and tibia in proportion to their lengths; the body carries ``mass - 6 leg_mass``.
Inertias are those of solid cylinders and spheres (each leg link also carries its servo's rotor,
``HexapodParams.rotor_inertia``) and are written in the file (load it with
``URDF_USE_INERTIA_FROM_FILE``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from climb_env.errors import InvalidValueError
from planner import LEG_NAMES, HexapodParams

TIBIA_COLLISION_GAP = 0.06
"""The tibia's collision capsule ends this far before the toe centre [m], so that only the toe
sphere touches a wall the tibia approaches at more than ~5 degrees."""
JOINT_VELOCITY_LIMIT = 10.0
"""Velocity limit written in the URDF [rad/s] (informative: the simulator applies torques)."""

LINK_SUFFIXES = ("coxa", "femur", "tibia", "toe")
JOINT_SUFFIXES = ("coxa_joint", "femur_joint", "tibia_joint")


def joint_names() -> list[str]:
    """Names of the 18 revolute joints, leg-major in the order LF..RB, coxa/femur/tibia."""
    return [f"{leg}_{suffix}" for leg in LEG_NAMES for suffix in JOINT_SUFFIXES]


def toe_link_names() -> list[str]:
    """Names of the six toe links, in leg order."""
    return [f"{leg}_toe" for leg in LEG_NAMES]


@dataclass(frozen=True)
class LinkMasses:
    """Masses of the links of one leg and of the body [kg]."""

    body: float
    coxa: float
    femur: float
    tibia: float
    toe: float

    @property
    def total(self) -> float:
        """The robot's total mass [kg]."""
        return self.body + 6 * (self.coxa + self.femur + self.tibia + self.toe)


def link_masses(params: HexapodParams) -> LinkMasses:
    """The mass split used in the URDF; raises :class:`~climb_env.errors.InvalidValueError` (a
    ``ValueError``) when the legs would be massless."""
    if params.leg_mass <= 0:
        raise InvalidValueError("HexapodParams.leg_mass", params.leg_mass, "be positive [kg]", message=(
            "the simulator needs massive leg links: set HexapodParams.leg_mass > 0 "
            f"(got {params.leg_mass} kg)"))
    return LinkMasses(params.body_mass, *params.link_masses())


def _f(x: float) -> str:
    return f"{float(x):.10g}"


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _cylinder_inertia(mass: float, radius: float, length: float, axis: str) -> tuple[float, float, float]:
    """Diagonal inertia (ixx, iyy, izz) of a solid cylinder about its centre [kg m^2]."""
    along = mass * radius**2 / 2
    across = mass * (3 * radius**2 + length**2) / 12
    if axis == "x":
        return along, across, across
    return across, across, along


def _inertial(mass: float, origin_xyz, diag) -> str:
    ixx, iyy, izz = diag
    return (f'    <inertial>\n      <origin xyz="{_vec(origin_xyz)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(mass)}"/>\n'
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>\n'
            "    </inertial>\n")


def _capsule_along_x(start: float, end: float, radius: float, material: str, collision: bool,
                     visual_radius: float | None = None, visual_end: float | None = None) -> str:
    """Visual and collision capsule whose axis segment runs from x = start to x = end."""
    half_pi = _f(np.pi / 2)
    text = ""
    v_end = end if visual_end is None else visual_end
    v_radius = radius if visual_radius is None else visual_radius
    text += (f'    <visual>\n      <origin xyz="{_f((start + v_end) / 2)} 0 0" rpy="0 {half_pi} 0"/>\n'
             f'      <geometry><capsule radius="{_f(v_radius)}" length="{_f(v_end - start)}"/></geometry>\n'
             f'      <material name="{material}"/>\n    </visual>\n')
    if collision:
        text += (f'    <collision>\n      <origin xyz="{_f((start + end) / 2)} 0 0" rpy="0 {half_pi} 0"/>\n'
                 f'      <geometry><capsule radius="{_f(radius)}" length="{_f(end - start)}"/></geometry>\n'
                 "    </collision>\n")
    return text


def _joint(name: str, kind: str, parent: str, child: str, xyz, rpy, axis=None,
           limits: tuple[float, float] | None = None, effort: float = 0.0) -> str:
    text = (f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
            f'    <child link="{child}"/>\n    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n')
    if axis is not None:
        text += f'    <axis xyz="{_vec(axis)}"/>\n'
    if limits is not None:
        text += (f'    <limit lower="{_f(limits[0])}" upper="{_f(limits[1])}" effort="{_f(effort)}" '
                 f'velocity="{_f(JOINT_VELOCITY_LIMIT)}"/>\n'
                 '    <dynamics damping="0" friction="0"/>\n')
    return text + "  </joint>\n"


def hexapod_urdf(params: HexapodParams | None = None) -> str:
    """The URDF text of the hexapod described by ``params`` (default :class:`HexapodParams`)."""
    p = params if params is not None else HexapodParams()
    masses = link_masses(p)
    r = p.link_radius
    parts = ['<?xml version="1.0"?>\n<robot name="hexapod">\n',
             '  <material name="body"><color rgba="0.35 0.35 0.4 1"/></material>\n',
             '  <material name="leg"><color rgba="0.2 0.45 0.8 1"/></material>\n',
             '  <material name="toe"><color rgba="0.85 0.25 0.2 1"/></material>\n']

    body_inertia = _cylinder_inertia(masses.body, p.hip_radius, p.body_thickness, "z")
    parts.append('  <link name="body">\n' + _inertial(masses.body, (0, 0, 0), body_inertia)
                 + '    <visual>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                 f'      <geometry><cylinder radius="{_f(p.hip_radius)}" length="{_f(p.body_thickness)}"/>'
                 '</geometry>\n      <material name="body"/>\n    </visual>\n'
                 '    <collision>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                 f'      <geometry><cylinder radius="{_f(p.hip_radius)}" length="{_f(p.body_thickness)}"/>'
                 '</geometry>\n    </collision>\n  </link>\n')

    hips = p.hip_positions()
    limits = ((-p.coxa_limit, p.coxa_limit), tuple(p.femur_limits), tuple(p.tibia_limits))
    tibia_end = p.tibia_length - TIBIA_COLLISION_GAP
    for leg, name in enumerate(LEG_NAMES):
        segments = (("coxa", p.coxa_length, masses.coxa), ("femur", p.femur_length, masses.femur),
                    ("tibia", p.tibia_length, masses.tibia))
        for suffix, length, mass in segments:
            # plus the driving servo's rotor, a thin disc: rotor_inertia about the joint axis (z for
            # the coxa, y for femur and tibia), half of it about the two other axes
            rotor = np.full(3, p.rotor_inertia / 2)
            rotor[2 if suffix == "coxa" else 1] = p.rotor_inertia
            inertia = tuple(np.add(_cylinder_inertia(mass, r, length, "x"), rotor))
            if suffix == "tibia":
                shape = _capsule_along_x(0.0, tibia_end, r, "leg", True, visual_radius=0.6 * r,
                                         visual_end=length)
            else:
                shape = _capsule_along_x(0.0, length, r, "leg", True)
            parts.append(f'  <link name="{name}_{suffix}">\n'
                         + _inertial(mass, (length / 2, 0, 0), inertia) + shape + "  </link>\n")
        toe_inertia = (2 / 5 * masses.toe * p.toe_radius**2,) * 3
        parts.append(f'  <link name="{name}_toe">\n' + _inertial(masses.toe, (0, 0, 0), toe_inertia)
                     + f'    <visual>\n      <geometry><sphere radius="{_f(p.toe_radius)}"/></geometry>\n'
                     '      <material name="toe"/>\n    </visual>\n'
                     f'    <collision>\n      <geometry><sphere radius="{_f(p.toe_radius)}"/></geometry>\n'
                     "    </collision>\n  </link>\n")

        parts.append(_joint(f"{name}_coxa_joint", "revolute", "body", f"{name}_coxa", hips[leg],
                            (0, 0, p.mount_yaw[leg]), (0, 0, 1), limits[0], p.tau_max))
        parts.append(_joint(f"{name}_femur_joint", "revolute", f"{name}_coxa", f"{name}_femur",
                            (p.coxa_length, 0, 0), (0, 0, 0), (0, -1, 0), limits[1], p.tau_max))
        parts.append(_joint(f"{name}_tibia_joint", "revolute", f"{name}_femur", f"{name}_tibia",
                            (p.femur_length, 0, 0), (0, 0, 0), (0, -1, 0), limits[2], p.tau_max))
        parts.append(_joint(f"{name}_toe_joint", "fixed", f"{name}_tibia", f"{name}_toe",
                            (p.tibia_length, 0, 0), (0, 0, 0)))
    parts.append("</robot>\n")
    return "".join(parts)
