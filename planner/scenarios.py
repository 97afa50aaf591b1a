"""The paper's wall profiles (section V) as :class:`~planner.terrain.Terrain` values.

All walls are vertical. The left wall's face is the plane ``x = -gap / 2`` (normal +x), the right
wall's ``x = +gap / 2`` (normal -x); the robot climbs +z and "forward" is +y.
"""

from __future__ import annotations

import numpy as np

from planner.terrain import Box, ContactRegion, Terrain

WALL_GAP = 1.23
"""Distance between the parallel walls in the paper [m]."""
WALL_THICKNESS = 0.1
"""Thickness of the simulated wall slabs [m]."""
WALL_WIDTH = 2.0
"""Width of the walls along y [m]."""
WALL_HEIGHT = 3.0
"""Height of the walls [m]; they stand on z = 0."""
START_HEIGHT = 0.5
"""Height of the body's centre of mass at the start [m]."""


def wall_face(wall: str, x: float, y_range: tuple[float, float], z_range: tuple[float, float],
              name: str, mu: float) -> ContactRegion:
    """A rectangle on the vertical plane ``x = const``, facing the gap."""
    (y0, y1), (z0, z1) = y_range, z_range
    normal = np.array([1.0, 0.0, 0.0]) if wall == "left" else np.array([-1.0, 0.0, 0.0])
    vertices = np.array([[x, y0, z0], [x, y1, z0], [x, y1, z1], [x, y0, z1]])
    return ContactRegion(name, wall, vertices, normal, mu)


def wall_slab(wall: str, face_x: float, name: str, y_range=(-WALL_WIDTH / 2, WALL_WIDTH / 2),
              z_range=(0.0, WALL_HEIGHT)) -> Box:
    """The solid behind a wall face at ``x = face_x``."""
    outward = -1.0 if wall == "left" else 1.0
    (y0, y1), (z0, z1) = y_range, z_range
    center = [face_x + outward * WALL_THICKNESS / 2, (y0 + y1) / 2, (z0 + z1) / 2]
    return Box(center, [WALL_THICKNESS / 2, (y1 - y0) / 2, (z1 - z0) / 2], 0.0, name)


def parallel(gap: float = WALL_GAP, mu: float = 1.0, climb: float = 0.5) -> Terrain:
    """Two flat parallel walls ``gap`` apart [m]; the goal is ``climb`` [m] above the start."""
    half = gap / 2
    y_range, z_range = (-WALL_WIDTH / 2, WALL_WIDTH / 2), (0.0, WALL_HEIGHT)
    regions = (wall_face("left", -half, y_range, z_range, "left", mu),
               wall_face("right", half, y_range, z_range, "right", mu))
    boxes = (wall_slab("left", -half, "left wall"), wall_slab("right", half, "right wall"))
    start = np.array([0.0, 0.0, START_HEIGHT])
    return Terrain("parallel", regions, boxes, start, start + [0.0, 0.0, climb])
