"""The PyBullet backend: the hexapod between the walls of a terrain (:class:`ClimbSim`), what it
measures (:class:`Readout`), the walls it builds and the URDF it loads."""

from climb_env.sim.display import NO_DISPLAY, display_available
from climb_env.sim.readout import BodyState, Readout, ToeContacts
from climb_env.sim.simulator import (
    LEG_FRICTION,
    ROLLING_FRICTION,
    TOE_FRICTION,
    ClimbSim,
    quaternion_from_matrix,
)
from climb_env.sim.urdf import hexapod_urdf, joint_names, link_masses, toe_link_names
from climb_env.sim.walls import wall_friction, wall_offsets

__all__ = [
    "LEG_FRICTION", "NO_DISPLAY", "ROLLING_FRICTION", "TOE_FRICTION", "BodyState", "ClimbSim", "Readout",
    "ToeContacts", "display_available", "hexapod_urdf", "joint_names", "link_masses",
    "quaternion_from_matrix", "toe_link_names", "wall_friction", "wall_offsets",
]
