"""Walls as planar convex contact regions, plus the solid boxes the simulator builds from them.

A :class:`ContactRegion` is a convex polygon in a plane, with the plane's inward normal (pointing
from the wall into the free space between the walls) and a friction coefficient. The posture
planner reads it as ``A_r p <= b_r`` plus the plane equation (constraint D); the force planner
reads its normal and mu; the simulator builds the :class:`Box` solids. One :class:`Terrain` holds
both, so the planned walls and the simulated walls cannot drift apart.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from planner.errors import InvalidInputError, checked_array

WALL_SIDES = ("left", "right")


@dataclass(frozen=True, eq=False)
class ContactRegion:
    """A convex polygon of wall where toes may be placed.

    Attributes:
        name: unique name within the terrain.
        wall: ``"left"`` (reached by LF, LM, LB) or ``"right"`` (RF, RM, RB).
        vertices: polygon corners in the world frame, in order around the polygon, (k, 3) [m].
        normal: inward unit normal of the plane, from the wall toward the robot, (3,).
        mu: friction coefficient between toe and this region (> 0).
        clearance: half-spaces ``n @ p <= d`` as rows ``[n_x, n_y, n_z, d]``, (k, 4) [-, m], that
            a whole leg (hip, knee, body) must stay in while its toe stands on this region, and
            that the toe's previous foothold must lie in too (the swing's path to this region):
            how the posture planner keeps legs clear of an obstacle next to the region. The
            robot's own extent (link radius, knee height) is added by the planner. Empty: no
            obstacle to keep clear of.
    """

    name: str
    wall: str
    vertices: np.ndarray
    normal: np.ndarray
    mu: float = 1.0
    clearance: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

    def __post_init__(self) -> None:
        if self.wall not in WALL_SIDES:
            raise InvalidInputError(
                f"region {self.name!r}: wall must be 'left' or 'right', got {self.wall!r}")
        vertices = checked_array(self.vertices, (-1, 3), f"region {self.name!r} vertices")
        if len(vertices) < 3:
            raise InvalidInputError(f"region {self.name!r} needs at least 3 vertices")
        normal = checked_array(self.normal, (3,), f"region {self.name!r} normal")
        norm = np.linalg.norm(normal)
        if norm < 1e-9:
            raise InvalidInputError(f"region {self.name!r}: the normal is zero")
        normal = normal / norm
        if not np.isfinite(self.mu) or self.mu <= 0:
            raise InvalidInputError(f"region {self.name!r}: mu must be positive, got {self.mu}")
        offsets = (vertices - vertices[0]) @ normal
        if np.max(np.abs(offsets)) > 1e-6:
            raise InvalidInputError(
                f"region {self.name!r}: the vertices are not in one plane with the given normal "
                f"(off by up to {np.max(np.abs(offsets)):.2e} m)")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "mu", float(self.mu))
        clearance = self.clearance if np.size(self.clearance) else np.zeros((0, 4))
        clearance = checked_array(clearance, (-1, 4), f"region {self.name!r} clearance")
        norms = np.linalg.norm(clearance[:, :3], axis=1)
        if np.any(norms < 1e-9):
            raise InvalidInputError(f"region {self.name!r}: a clearance row has a zero normal")
        object.__setattr__(self, "clearance", clearance / norms[:, None])
        a, b = self._edge_halfspaces()
        inside = a @ vertices.mean(axis=0) - b
        if np.any(inside > -1e-9) or np.any((a @ vertices.T - b[:, None]) > 1e-9):
            raise InvalidInputError(
                f"region {self.name!r}: the polygon is not convex or its vertices are not in order")

    @cached_property
    def _edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The in-plane edges as ``A p <= b``, computed once (a region is immutable)."""
        return self._edge_halfspaces()

    def _edge_halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        v = self.vertices
        centroid = v.mean(axis=0)
        rows, rhs = [], []
        for a, b in zip(v, np.roll(v, -1, axis=0)):
            outward = np.cross(b - a, self.normal)
            length = np.linalg.norm(outward)
            if length < 1e-12:
                raise InvalidInputError(f"region {self.name!r} has a repeated vertex")
            outward /= length
            if outward @ (centroid - a) > 0:
                outward = -outward
            rows.append(outward)
            rhs.append(outward @ a)
        return np.array(rows), np.array(rhs)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """In-plane edges as ``A p <= b`` (A (k, 3), b (k,)); the plane itself is :meth:`plane`.
        The arrays are shared between calls: do not modify them."""
        return self._edges

    def plane(self) -> tuple[np.ndarray, float]:
        """The plane as ``(n, d)`` with ``n @ p == d`` on it and ``n @ p > d`` on the robot's side."""
        return self.normal, float(self.normal @ self.vertices[0])

    def contains(self, point, tol: float = 1e-6) -> bool:
        """Whether ``point`` (3,) [m] lies on the plane and inside the polygon, within ``tol`` [m]."""
        p = checked_array(point, (3,), "point")
        a, b = self.halfspaces()
        n, d = self.plane()
        return bool(abs(n @ p - d) <= tol and np.all(a @ p - b <= tol))

    def to_dict(self) -> dict:
        data = {"name": self.name, "wall": self.wall, "vertices": self.vertices.tolist(),
                "normal": self.normal.tolist(), "mu": self.mu}
        if len(self.clearance):
            data["clearance"] = self.clearance.tolist()
        return data


@dataclass(frozen=True, eq=False)
class Box:
    """A solid box of the environment (a wall slab, a step, an obstacle).

    Attributes:
        center: box centre in the world frame, (3,) [m].
        half_extents: half sizes along the box's own axes, (3,) [m].
        yaw: rotation of the box about the world z axis [rad].
        name: a label for plots and the simulator.
    """

    center: np.ndarray
    half_extents: np.ndarray
    yaw: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", checked_array(self.center, (3,), f"box {self.name!r} center"))
        half = checked_array(self.half_extents, (3,), f"box {self.name!r} half_extents")
        if np.any(half <= 0):
            raise InvalidInputError(f"box {self.name!r}: half_extents must be positive, got {half}")
        object.__setattr__(self, "half_extents", half)
        object.__setattr__(self, "yaw", float(self.yaw))

    def rotation(self) -> np.ndarray:
        """Rotation box->world, (3, 3)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict:
        return {"name": self.name, "center": self.center.tolist(),
                "half_extents": self.half_extents.tolist(), "yaw": self.yaw}


@dataclass(frozen=True, eq=False)
class Terrain:
    """The walls: contact regions for the planner, boxes for the simulator, and the climb's ends.

    Attributes:
        name: a label.
        regions: the convex contact regions, each on the left or right wall.
        boxes: the solids to simulate (the regions are faces of these, or lie on them).
        start_com: body centre of mass at the start, world frame, (3,) [m].
        goal_com: body centre of mass to reach, world frame, (3,) [m].
        goal_rpy: body roll, pitch, yaw at the goal, (3,) [rad].
    """

    name: str
    regions: tuple[ContactRegion, ...]
    boxes: tuple[Box, ...]
    start_com: np.ndarray
    goal_com: np.ndarray
    goal_rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        regions = tuple(self.regions)
        if not regions:
            raise InvalidInputError(f"terrain {self.name!r} has no contact region")
        for wall in WALL_SIDES:
            if not any(r.wall == wall for r in regions):
                raise InvalidInputError(f"terrain {self.name!r} has no region on the {wall} wall")
        names = [r.name for r in regions]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"terrain {self.name!r}: region names must be unique, got {names}")
        object.__setattr__(self, "regions", regions)
        object.__setattr__(self, "boxes", tuple(self.boxes))
        object.__setattr__(self, "start_com", checked_array(self.start_com, (3,), "start_com"))
        object.__setattr__(self, "goal_com", checked_array(self.goal_com, (3,), "goal_com"))
        object.__setattr__(self, "goal_rpy", checked_array(self.goal_rpy, (3,), "goal_rpy"))

    def regions_on(self, wall: str) -> tuple[ContactRegion, ...]:
        """The regions of one wall, ``"left"`` or ``"right"``."""
        if wall not in WALL_SIDES:
            raise InvalidInputError(f"wall must be 'left' or 'right', got {wall!r}")
        return tuple(r for r in self.regions if r.wall == wall)

    def region(self, name: str) -> ContactRegion:
        for r in self.regions:
            if r.name == name:
                return r
        raise InvalidInputError(f"terrain {self.name!r} has no region {name!r}; it has "
                                f"{[r.name for r in self.regions]}")

    def region_at(self, point, wall: str | None = None, tol: float = 1e-4) -> ContactRegion | None:
        """The region containing ``point`` (3,) [m], or None."""
        candidates = self.regions if wall is None else self.regions_on(wall)
        for r in candidates:
            if r.contains(point, tol):
                return r
        return None

    def with_mu(self, mu: float) -> Terrain:
        """The same terrain with every region's friction coefficient set to ``mu``."""
        regions = tuple(replace(r, mu=mu) for r in self.regions)
        return Terrain(self.name, regions, self.boxes, self.start_com, self.goal_com, self.goal_rpy)

    # --- files -----------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {"name": self.name, "regions": [r.to_dict() for r in self.regions],
                "boxes": [b.to_dict() for b in self.boxes], "start_com": self.start_com.tolist(),
                "goal_com": self.goal_com.tolist(), "goal_rpy": self.goal_rpy.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> Terrain:
        """Build a terrain from a dict as written by :meth:`to_dict` (or by hand in YAML/JSON)."""
        if not isinstance(data, dict):
            raise InvalidInputError("a terrain description must be a mapping with keys "
                                    "name, regions, boxes, start_com, goal_com")
        missing = [k for k in ("regions", "start_com", "goal_com") if k not in data]
        if missing:
            raise InvalidInputError(f"terrain description is missing {missing}")
        try:
            regions = tuple(ContactRegion(r["name"], r["wall"], r["vertices"], r["normal"],
                                          r.get("mu", 1.0), r.get("clearance", np.zeros((0, 4))))
                            for r in data["regions"])
            boxes = tuple(Box(b["center"], b["half_extents"], b.get("yaw", 0.0), b.get("name", ""))
                          for b in data.get("boxes", []))
        except (KeyError, TypeError) as err:
            raise InvalidInputError(
                f"terrain description: a region needs name, wall, vertices, normal (and mu); a box "
                f"needs center and half_extents; problem: {err!r}") from err
        return cls(data.get("name", "custom"), regions, boxes, data["start_com"], data["goal_com"],
                   data.get("goal_rpy", [0.0, 0.0, 0.0]))

    def save(self, path: str | Path) -> None:
        """Write the terrain as JSON, or YAML when the suffix is .yaml/.yml."""
        path = Path(path)
        if path.suffix in (".yaml", ".yml"):
            import yaml

            path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        else:
            path.write_text(json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> Terrain:
        """Read a terrain from a JSON or YAML file (see :meth:`to_dict` for the keys)."""
        path = Path(path)
        if not path.exists():
            raise InvalidInputError(f"terrain file {path} does not exist")
        text = path.read_text()
        if path.suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
        return cls.from_dict(data)
