"""The walls: convex contact regions for the planner and solid boxes for the simulator, in one
:class:`Terrain`; the paper's scenarios (:mod:`planner.terrain.scenarios`)."""

from planner.terrain import scenarios
from planner.terrain.walls import WALL_SIDES, Box, ContactRegion, Terrain

__all__ = ["WALL_SIDES", "Box", "ContactRegion", "Terrain", "scenarios"]
