"""The paper's wall profiles (section V) as :class:`~planner.terrain.Terrain` values.

All walls are vertical. The left wall's face is the plane ``x = -gap / 2`` (normal +x), the right
wall's ``x = +gap / 2`` (normal -x); the robot climbs +z and "forward" is +y. Every scenario
carries both the convex contact regions the posture planner reads and the solid boxes the
simulator builds; the regions are faces of those boxes.

Regions next to a step edge or an obstacle are kept ``EDGE_MARGIN`` away from it, so a toe sphere
planned on the region's border does not touch the neighbouring solid.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner.errors import InvalidInputError
from planner.terrain.walls import Box, ContactRegion, Terrain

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
EDGE_MARGIN = 0.02
"""Clearance between a contact region and a neighbouring step or obstacle [m]."""

STEP_THICKNESS = 0.04
"""How far the steps stand out of the walls, toward the robot [m] (paper: 40 mm)."""
STEP_HEIGHT = 0.2
"""Vertical size of the steps [m] (paper: 200 mm)."""
STEP_BOTTOM = 0.75
"""Height of the steps' lower edge [m]."""
TIBIA_SLOPE = 1.5
"""How steeply the tibia of a toe on the wall rises from it, at most [-] (56 deg from the wall's
horizontal; measured over the built-in climbs' stances). A toe below a step must stand far enough
under it that its tibia passes the step's underside: :func:`steps`."""
TIBIA_OVERHANG = 0.005
"""How much farther from the wall a tibia's surface reaches than its toe's [m]: the link radius
(20 mm) minus the toe radius (15 mm) of the default robot."""

OBSTACLE_Y = (-WALL_WIDTH / 2, -0.05)
"""Extent of the obstacle along y [m]: it fills the back of the gap and leaves the front free."""
OBSTACLE_Z = (0.95, 1.2)
"""Extent of the obstacle along z [m]; the robot starts underneath it."""


def wall_face(wall: str, x: float, y_range: tuple[float, float], z_range: tuple[float, float],
              name: str, mu: float) -> ContactRegion:
    """A rectangle on the vertical plane ``x = const``, facing the gap."""
    (y0, y1), (z0, z1) = y_range, z_range
    normal = np.array([1.0, 0.0, 0.0]) if wall == "left" else np.array([-1.0, 0.0, 0.0])
    vertices = np.array([[x, y0, z0], [x, y1, z0], [x, y1, z1], [x, y0, z1]])
    return ContactRegion(name, wall, vertices, normal, mu)


def wall_slab(wall: str, face_x: float, name: str, y_range=(-WALL_WIDTH / 2, WALL_WIDTH / 2),
              z_range=(0.0, WALL_HEIGHT), thickness: float = WALL_THICKNESS) -> Box:
    """The solid of ``thickness`` [m] behind a wall face at ``x = face_x``."""
    outward = -1.0 if wall == "left" else 1.0
    (y0, y1), (z0, z1) = y_range, z_range
    center = [face_x + outward * thickness / 2, (y0 + y1) / 2, (z0 + z1) / 2]
    return Box(center, [thickness / 2, (y1 - y0) / 2, (z1 - z0) / 2], 0.0, name)


def _check(mu: float, climb: float) -> None:
    if not np.isfinite(mu) or mu <= 0:
        raise InvalidInputError(f"mu must be positive, got {mu}")
    if not np.isfinite(climb) or climb <= 0:
        raise InvalidInputError(f"climb must be a positive height [m], got {climb}")


def parallel(gap: float = WALL_GAP, mu: float = 1.0, climb: float = 0.5) -> Terrain:
    """Two flat parallel walls ``gap`` apart [m]; the goal is ``climb`` [m] above the start."""
    _check(mu, climb)
    half = gap / 2
    y_range, z_range = (-WALL_WIDTH / 2, WALL_WIDTH / 2), (0.0, WALL_HEIGHT)
    regions = (wall_face("left", -half, y_range, z_range, "left", mu),
               wall_face("right", half, y_range, z_range, "right", mu))
    boxes = (wall_slab("left", -half, "left wall"), wall_slab("right", half, "right wall"))
    start = np.array([0.0, 0.0, START_HEIGHT])
    return Terrain("parallel", regions, boxes, start, start + [0.0, 0.0, climb])


def steps(gap: float = WALL_GAP, mu: float = 1.0, climb: float = 0.6,
          thickness: float = STEP_THICKNESS, height: float = STEP_HEIGHT,
          bottom: float = STEP_BOTTOM) -> Terrain:
    """Parallel walls ``gap`` apart with a step on each, ``thickness`` x ``height`` [m] (paper V-A).

    Each wall has three regions: the wall below the step, the step's face (``thickness`` closer to
    the robot, from ``bottom`` to ``bottom + height``), and the wall above the step. The step's
    top and bottom surfaces are horizontal and not contact regions. The region below the step ends
    ``TIBIA_SLOPE * (thickness + TIBIA_OVERHANG)`` (plus ``EDGE_MARGIN``) below it, so that the
    tibia of a toe standing there clears the step's underside (with only ``EDGE_MARGIN`` the
    middle legs' tibias rested on it in the default climb and unloaded their toes).
    """
    _check(mu, climb)
    below = bottom - EDGE_MARGIN - TIBIA_SLOPE * (thickness + TIBIA_OVERHANG)
    if not 0 < thickness < gap / 2 or height <= 2 * EDGE_MARGIN or below <= 0:
        raise InvalidInputError(
            "steps: need 0 < thickness < gap / 2, height > 2 * EDGE_MARGIN and the step high enough "
            f"for a region below it (bottom > {bottom - below:.3f} m); got {thickness}, {height}, {bottom}")
    half = gap / 2
    y_range = (-WALL_WIDTH / 2, WALL_WIDTH / 2)
    top = bottom + height
    regions, boxes = [], []
    for wall, sign in (("left", -1.0), ("right", 1.0)):
        face, step_face = sign * half, sign * (half - thickness)
        regions += [
            wall_face(wall, face, y_range, (0.0, below), f"{wall} below step", mu),
            wall_face(wall, step_face, y_range, (bottom, top), f"{wall} step", mu),
            wall_face(wall, face, y_range, (top + EDGE_MARGIN, WALL_HEIGHT), f"{wall} above step", mu),
        ]
        boxes += [wall_slab(wall, face, f"{wall} wall"),
                  wall_slab(wall, step_face, f"{wall} step", z_range=(bottom, top), thickness=thickness)]
    start = np.array([0.0, 0.0, START_HEIGHT])
    return Terrain("steps", tuple(regions), tuple(boxes), start, start + [0.0, 0.0, climb])


def obstacle(gap: float = WALL_GAP, mu: float = 1.0, obstacle_y: tuple[float, float] = OBSTACLE_Y,
             obstacle_z: tuple[float, float] = OBSTACLE_Z, climb: float = 0.8, advance: float = 0.1
             ) -> Terrain:
    """Parallel walls with an obstacle spanning the gap above the start (paper V-B, Fig. 1).

    The obstacle is a box between the walls over ``obstacle_y`` x ``obstacle_z`` [m]; the robot
    starts underneath it and must climb forward past its front edge, then up. Each wall is split
    into three convex rectangles: ``lower`` (below the obstacle, full width), ``front`` (the
    column in front of the obstacle, full height) and ``upper`` (above it, full width); they
    overlap. Each region carries the obstacle's face on its side as its clearance half-space
    (below, in front, above), so a leg whose toe stands on it stays on that side of the obstacle
    (hip, knee, body and the swing included, see :class:`~planner.terrain.ContactRegion`).
    The start is under the obstacle, 0.1 m behind its front edge, and the goal ``climb`` [m]
    above and ``advance`` [m] forward of the start. With the planner's default step bounds the
    climb takes 12 rounds (:data:`ROUNDS`): the robot walks forward under the obstacle with its
    knees below it until the back legs are clear of its front edge, climbs in front of it, and
    steps onto the upper rectangles at the end. (The paper plans 8 rounds, without legs in its
    model: with our geometry 8 rounds that keep the legs clear end ~0.2 m short of the goal.)
    """
    _check(mu, climb)
    (y0, y1), (z0, z1) = obstacle_y, obstacle_z
    if not (-WALL_WIDTH / 2 <= y0 < y1 < WALL_WIDTH / 2 - 0.1 and EDGE_MARGIN < z0 < z1 < WALL_HEIGHT):
        raise InvalidInputError(f"obstacle: the box {obstacle_y} x {obstacle_z} must lie on the walls "
                                "and leave part of the gap free in front")
    half = gap / 2
    width = (-WALL_WIDTH / 2, WALL_WIDTH / 2)
    # a leg on a region stays on the region's side of the obstacle, EDGE_MARGIN away from its face:
    # rows [n, d] of n . p <= d
    m = EDGE_MARGIN
    below, in_front, above = [0.0, 0.0, 1.0, z0 - m], [0.0, -1.0, 0.0, -y1 - m], [0.0, 0.0, -1.0, -z1 - m]
    regions, boxes = [], []
    for wall, sign in (("left", -1.0), ("right", 1.0)):
        face = sign * half
        regions += [
            replace(wall_face(wall, face, width, (0.0, z0 - EDGE_MARGIN), f"{wall} lower", mu),
                    clearance=[below]),
            replace(wall_face(wall, face, (y1 + EDGE_MARGIN, WALL_WIDTH / 2), (0.0, WALL_HEIGHT),
                              f"{wall} front", mu), clearance=[in_front]),
            replace(wall_face(wall, face, width, (z1 + EDGE_MARGIN, WALL_HEIGHT), f"{wall} upper", mu),
                    clearance=[above]),
        ]
        boxes.append(wall_slab(wall, face, f"{wall} wall"))
    boxes.append(Box([0.0, (y0 + y1) / 2, (z0 + z1) / 2], [half, (y1 - y0) / 2, (z1 - z0) / 2], 0.0,
                     "obstacle"))
    start = np.array([0.0, y1 - 0.10, START_HEIGHT])
    return Terrain("obstacle", tuple(regions), tuple(boxes), start, start + [0.0, advance, climb])


def angled(alpha_deg: float = 20.0, gap: float = WALL_GAP, mu: float = 1.0, climb: float = 0.5) -> Terrain:
    """Two flat walls at a horizontal angle ``alpha_deg`` [deg] (paper V-C).

    Each wall is turned by ``alpha / 2`` about a vertical axis through the middle legs' contact
    line (y = 0), so the walls converge toward +y for ``alpha > 0`` and the distance between the
    middle legs' toes, at y = 0, stays ``gap`` (the parallel-wall value).
    """
    _check(mu, climb)
    if not np.isfinite(alpha_deg) or not -60.0 <= alpha_deg <= 60.0:
        raise InvalidInputError(f"angled: alpha_deg must be in [-60, 60] deg, got {alpha_deg}")
    half_angle = np.deg2rad(alpha_deg) / 2
    c, s = np.cos(half_angle), np.sin(half_angle)
    half = gap / 2
    regions, boxes = [], []
    for wall, sign in (("left", -1.0), ("right", 1.0)):
        along = np.array([-sign * s, c, 0.0])          # in the wall, forward
        normal = np.array([-sign * c, -s, 0.0])        # inward, toward the robot
        anchor = np.array([sign * half, 0.0, 0.0])
        t0, t1 = -WALL_WIDTH / 2, WALL_WIDTH / 2
        up = np.array([0.0, 0.0, WALL_HEIGHT])
        vertices = np.array([anchor + t0 * along, anchor + t1 * along,
                             anchor + t1 * along + up, anchor + t0 * along + up])
        regions.append(ContactRegion(wall, wall, vertices, normal, mu))
        center = anchor - normal * WALL_THICKNESS / 2 + [0.0, 0.0, WALL_HEIGHT / 2]
        yaw = float(np.arctan2(-normal[1], -normal[0]))   # the box's x axis points out of the gap
        boxes.append(Box(center, [WALL_THICKNESS / 2, WALL_WIDTH / 2, WALL_HEIGHT / 2], yaw, f"{wall} wall"))
    start = np.array([0.0, 0.0, START_HEIGHT])
    return Terrain(f"angled {alpha_deg:g} deg", tuple(regions), tuple(boxes), start,
                   start + [0.0, 0.0, climb])


def banded(gap: float = WALL_GAP, mu: float = 1.0, band: tuple[float, float] = (0.65, 0.75),
           climb: float = 0.5) -> Terrain:
    """Two parallel walls ``gap`` apart with a horizontal band missing on both: no wall at all
    between heights ``band`` [m] (a crack, a window, a missing course of bricks).

    Each wall is two regions, below and above the band (``EDGE_MARGIN`` away from its edges), on
    two solid slabs; the toes must step across the band. Not one of the paper's scenarios: a
    family of the terrain suite (:mod:`planner.suite`).
    """
    _check(mu, climb)
    low, high = (float(v) for v in band)
    if not EDGE_MARGIN < low < high < WALL_HEIGHT - EDGE_MARGIN:
        raise InvalidInputError(f"banded: the band {band} must lie on the walls, low < high [m]")
    half = gap / 2
    y_range = (-WALL_WIDTH / 2, WALL_WIDTH / 2)
    regions, boxes = [], []
    for wall, sign in (("left", -1.0), ("right", 1.0)):
        face = sign * half
        regions += [wall_face(wall, face, y_range, (0.0, low - EDGE_MARGIN), f"{wall} below band", mu),
                    wall_face(wall, face, y_range, (high + EDGE_MARGIN, WALL_HEIGHT), f"{wall} above band",
                              mu)]
        boxes += [wall_slab(wall, face, f"{wall} wall below", z_range=(0.0, low)),
                  wall_slab(wall, face, f"{wall} wall above", z_range=(high, WALL_HEIGHT))]
    start = np.array([0.0, 0.0, START_HEIGHT])
    return Terrain("banded", tuple(regions), tuple(boxes), start, start + [0.0, 0.0, climb])


BUILT_IN = {"parallel": parallel, "steps": steps, "obstacle": obstacle, "angled": angled}
"""The built-in scenarios by name, each a function returning a :class:`Terrain` with defaults."""
ROUNDS = {"parallel": 5, "steps": 6, "obstacle": 12, "angled": 5}
"""Rounds M that reach each built-in scenario's goal with the planner's default step bounds: the
body's distance to the goal over its step bound, except on ``obstacle``, whose detour under and in
front of the obstacle takes 12 rounds instead of 8."""


def by_name(name: str) -> Terrain:
    """The built-in scenario called ``name`` (one of :data:`BUILT_IN`), with its defaults."""
    if name not in BUILT_IN:
        raise InvalidInputError(f"unknown scenario {name!r}; choose one of {sorted(BUILT_IN)}")
    return BUILT_IN[name]()
