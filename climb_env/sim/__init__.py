"""The PyBullet backend: the hexapod between the walls of a terrain, and its URDF."""

from climb_env.sim.simulator import (
    LEG_FRICTION,
    ROLLING_FRICTION,
    TOE_FRICTION,
    BodyState,
    ClimbSim,
    Readout,
    ToeContacts,
    wall_friction,
    wall_offsets,
)
from climb_env.sim.urdf import hexapod_urdf, joint_names, link_masses, toe_link_names

__all__ = [
    "LEG_FRICTION", "ROLLING_FRICTION", "TOE_FRICTION", "BodyState", "ClimbSim", "Readout", "ToeContacts",
    "hexapod_urdf", "joint_names", "link_masses", "toe_link_names", "wall_friction", "wall_offsets",
]
