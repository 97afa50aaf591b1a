"""Convex hulls of contact regions: the tightest convex relaxation of "this toe stands on one of
these regions", which the branch-and-bound's nodes solve."""

from __future__ import annotations

import itertools

import numpy as np

from planner.terrain.walls import ContactRegion


def hull_2d(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Halfspaces ``A q <= b`` of the convex hull of points (k, 2), by the monotone chain."""
    pts = sorted(set(map(tuple, np.round(points, 12))))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    hull = np.array(lower[:-1] + upper[:-1])            # counter-clockwise
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.einsum("ij,ij->i", normals, hull)


def hull_3d(points: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Facets ``A p <= b`` of the convex hull of a few full-dimensional points (k, 3): every plane
    through three of them that has all points on one side (fine for the ~12 corners of a wall)."""
    rows: dict[tuple, tuple] = {}
    for i, j, k in itertools.combinations(range(len(points)), 3):
        normal = np.cross(points[j] - points[i], points[k] - points[i])
        length = np.linalg.norm(normal)
        if length < 1e-12:
            continue
        normal /= length
        side = points @ normal - normal @ points[i]
        for sign in (1.0, -1.0):
            if np.all(sign * side <= tol):
                key = tuple(np.round(np.append(sign * normal, sign * normal @ points[i]), 9))
                rows.setdefault(key, (sign * normal, sign * normal @ points[i]))
    a = np.array([r[0] for r in rows.values()])
    return a, np.array([r[1] for r in rows.values()])


_HULLS: dict[tuple, tuple] = {}
"""Hulls already computed, by the regions' geometry: a re-plan on the same walls (the environment's,
every round) does not compute them again (a 3-D hull costs ~20 ms)."""


def clear_hull_cache() -> None:
    """Forget the hulls computed so far (a benchmark timing first solves clears it before each)."""
    _HULLS.clear()


def region_hull(regions: list[ContactRegion]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The convex hull of the union of some regions of one wall as ``(C, d, E, f)``: C p <= d, E p = f.

    This is the tightest convex relaxation of "the toe lies in one of these regions" for one toe
    in one round (the projection of the disjunctive hull formulation).
    """
    key = tuple((r.vertices.tobytes(), r.vertices.shape, r.normal.tobytes()) for r in regions)
    hull = _HULLS.get(key)
    if hull is None:
        if len(_HULLS) > 4096:
            _HULLS.clear()
        hull = _HULLS[key] = _region_hull(regions)
        for array in hull:   # shared by every later caller: nobody may change it
            array.flags.writeable = False
    return hull


def _region_hull(regions: list[ContactRegion]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if len(regions) == 1:
        a, b = regions[0].halfspaces()
        n, d = regions[0].plane()
        return a, b, n[None], np.array([d])
    n, d = regions[0].plane()
    coplanar = all(np.allclose(r.normal, n) and abs(r.plane()[1] - d) < 1e-9 for r in regions)
    vertices = np.vstack([r.vertices for r in regions])
    if coplanar:
        u = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        a2, b2 = hull_2d(vertices @ np.stack([u, w], axis=1))
        return a2[:, :1] * u + a2[:, 1:2] * w, b2, n[None], np.array([d])
    a, b = hull_3d(vertices)
    return a, b, np.zeros((0, 3)), np.zeros(0)
