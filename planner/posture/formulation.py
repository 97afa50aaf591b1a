"""The posture problem (paper section IV-A) as data: its variables, constraints A-D and cost.

Decision variables, for each round ``j = 1..M`` (round 0 is the start posture: the terrain's start
with the toes at their nearest footholds, or a given :class:`StartPosture`, where a re-plan finds
the robot standing; its body rotation then enters round 1's cones and clearance rows exactly): the body's
centre of mass ``com[j]`` (3) [m], its roll, pitch, yaw ``rpy[j]`` (3) [rad], and the six toe
positions ``toes[j, i]`` (3 each) [m], all in the world frame; plus, in the MICP, one binary
``H[j, i, r]`` per round, toe and region ``r`` of that toe's wall. ``x`` stacks the rounds
``1..M``, each ``[com (3), rpy (3), toe LF (3), ..., toe RB (3)]`` (:data:`COM`, :data:`RPY`,
:data:`TOES` slice one round).

Constraints (the paper's A-D; docs/ARCHITECTURE.md, Choices the paper leaves open), each built by
a function of this module that returns its rows:

- **step bounds** (A, B), componentwise and linear (:func:`variable_bounds`, :func:`step_rows`):
  ``|com[j] - com[j-1]| <= com_step``, ``|rpy[j] - rpy[j-1]| <= rpy_step``,
  ``|toes[j, i] - toes[j-1, i]| <= toe_step``; and ``|rpy[j]| <= max_rotation``.
- **workspace** (C), a second-order cone around each leg's workspace centre
  (:func:`workspace_cones`): ``||toes[j, i] - com[b] - R(rpy[b]) v_i|| <= workspace_radius``
  where ``v_i`` and the radius come from :class:`~planner.model.robot.HexapodParams` and ``R`` is
  linearised (eq. 9, :func:`~planner.model.rotation.linearized_rotation_rows`) in the MICP and
  exact in the NLP. The body round ``b`` is explained under *gait* below. The linearised ``R``
  is not orthogonal (``|R v| = |v| sqrt(1 + |Theta x v|^2 / |v|^2)``), so an MICP plan checked
  with the exact rotation may leave a ball by a few mm at 6 deg (the ball keeps
  ``workspace_margin`` from the leg's true reach); ``method="nlp"`` removes that error.
- **contact regions** (D, :func:`region_choices`): each toe lies in exactly one region of its own
  wall, on the region's plane and inside its polygon, chosen by the binaries through a big-M
  formulation whose M is computed per region and per row from the variables' bounds (the
  tightest valid value). Walls with a single region need no binary.
- **leg clearance** (not the paper's, :func:`clearance_rows`): while a toe stands on a region with
  clearance half-spaces, the whole leg stays inside them.

Gait (how postures ``j-1 -> j`` are executed, which :mod:`planner.gait` follows): one leg at a
time, each toe is lifted from ``toes[j-1, i]`` and placed at ``toes[j, i]`` while the body stays
at pose ``j-1``; once all six legs have stepped, the body is pushed from pose ``j-1`` to pose ``j``
along the straight line in (com, rpy), e.g. in six equal pushes. Hence every toe of round ``j``
must lie in the workspace of the body of round ``j-1`` *and* of round ``j``: with the linearised
rotation the workspace condition is jointly convex in (toe, com, rpy), so it then holds at every
intermediate push. With ``interleaved=True`` the toe of round ``j`` must also be in the workspace
of the body of round ``j+1``, which makes any interleaving of leg steps and partial body pushes
within a round feasible (the paper's "lift one leg, push the body, lift the next leg" gait), at
the price of a tighter problem.

Cost (paper IV-A, :func:`cost_terms`): ``(q[M] - q_g)^T W_g (q[M] - q_g) + sum_{j=1..M} (J_COM +
J_ROT + J_S)`` with ``q`` the 18 toe coordinates and ``q_g`` the goal's nearest footholds
(:func:`~planner.posture.footholds.nearest_footholds`); we add the final body's distance to the
terrain's ``goal_com`` and ``goal_rpy`` to that goal term (weights ``goal_body``, ``goal_rot``),
or the last body may lag below its toes; and the shifting costs ``J_COM = dcom^T W_COM dcom``,
``J_ROT = drpy^T W_ROT drpy``, ``J_S = sum_i dtoe_i^T W_S dtoe_i`` over every round's step (the
paper's sum stops at M-1; we also charge the last step, so that the last round does not jump).
Weights are in :class:`PostureWeights`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from planner.errors import InvalidInputError
from planner.legs import LEG_NAMES, MIRROR_LEG, N_LEGS, wall_of
from planner.model.robot import HexapodParams
from planner.model.rotation import linearized_rotation_rows, rotation_matrix
from planner.posture.footholds import nearest_footholds
from planner.status import Status
from planner.terrain.walls import Terrain

ROUND_SIZE = 6 + 3 * N_LEGS
"""Continuous variables per round: com (3), rpy (3), six toes (18)."""
COM, RPY, TOES = slice(0, 3), slice(3, 6), slice(6, ROUND_SIZE)
"""Where the body position, the body rotation and the toes sit in one round of ``x``."""


def _vector3(value, name: str, positive: bool = True) -> np.ndarray:
    array = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(array)) or (positive and np.any(array <= 0)):
        raise InvalidInputError(f"{name} must be three positive finite numbers, got {value}")
    return array


@dataclass(frozen=True, eq=False)
class PostureWeights:
    """Diagonal weights of the posture planner's cost (paper IV-A); each is a 3-vector or a scalar.

    The cost is in m^2 and rad^2 multiplied by these weights; only their ratios matter.
    """

    goal: np.ndarray = field(default_factory=lambda: np.full(3, 10.0))
    """W_g, on each final toe's distance to its goal position [1/m^2]: how hard the goal pulls."""
    com: np.ndarray = field(default_factory=lambda: np.full(3, 1.0))
    """W_COM, on each round's COM step [1/m^2]."""
    rot: np.ndarray = field(default_factory=lambda: np.full(3, 10.0))
    """W_ROT, on each round's rotation step [1/rad^2]: larger keeps the body straighter."""
    toe: np.ndarray = field(default_factory=lambda: np.full(3, 1.0))
    """W_S, on each toe's step in each round [1/m^2]."""
    goal_body: np.ndarray = field(default_factory=lambda: np.full(3, 10.0))
    """On the final COM's distance to the terrain's goal_com [1/m^2] (not in the paper's q)."""
    goal_rot: np.ndarray = field(default_factory=lambda: np.full(3, 10.0))
    """On the final rpy's distance to the terrain's goal_rpy [1/rad^2] (not in the paper's q)."""

    def __post_init__(self) -> None:
        for name in ("goal", "com", "rot", "toe", "goal_body", "goal_rot"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (3,)).copy()
            if not np.all(np.isfinite(value)) or np.any(value < 0):
                raise InvalidInputError(f"PostureWeights.{name} must be non-negative, got {value}")
            object.__setattr__(self, name, value)

    def to_dict(self) -> dict:
        return {name: getattr(self, name).tolist() for name in
                ("goal", "com", "rot", "toe", "goal_body", "goal_rot")}


@dataclass(frozen=True, eq=False)
class StepBounds:
    """Componentwise bounds on what changes between consecutive rounds (constraints A and B)."""

    com: np.ndarray = field(default_factory=lambda: np.array([0.04, 0.08, 0.10]))
    """Largest COM step along x, y, z per round [m]."""
    rpy: np.ndarray = field(default_factory=lambda: np.deg2rad([4.0, 4.0, 4.0]))
    """Largest change of roll, pitch, yaw per round [rad]."""
    toe: np.ndarray = field(default_factory=lambda: np.array([0.06, 0.16, 0.20]))
    """Largest toe step along x, y, z per round [m]; x matters on steps and angled walls."""
    max_rotation: float = np.deg2rad(20.0)
    """Largest |roll|, |pitch|, |yaw| of any posture [rad]; eq. 9 is within 3 % below 10 deg."""

    def __post_init__(self) -> None:
        for name in ("com", "rpy", "toe"):
            object.__setattr__(self, name, _vector3(getattr(self, name), f"StepBounds.{name}"))
        if not np.isfinite(self.max_rotation) or not 0 < self.max_rotation <= np.pi / 2:
            raise InvalidInputError(
                f"StepBounds.max_rotation must be in (0, pi/2] rad, got {self.max_rotation}")
        object.__setattr__(self, "max_rotation", float(self.max_rotation))

    def per_round(self) -> np.ndarray:
        """The bounds of one round of ``x`` (com, rpy, six toes), (24,)."""
        return np.concatenate([self.com, self.rpy, np.tile(self.toe, N_LEGS)])

    def to_dict(self) -> dict:
        return {"com": self.com.tolist(), "rpy": self.rpy.tolist(), "toe": self.toe.tolist(),
                "max_rotation": self.max_rotation}


def rounds_to_goal(terrain: Terrain, steps: StepBounds | None = None) -> int:
    """The fewest rounds M whose COM step bounds cover the distance from the terrain's start to its
    goal (a detour, around an obstacle say, needs more)."""
    steps = steps if steps is not None else StepBounds()
    ratio = np.abs(terrain.goal_com - terrain.start_com) / steps.com
    return max(1, int(np.ceil(float(ratio.max()) - 1e-9)))


# --- constraints and cost, each as the rows it adds ---------------------------------------------


@dataclass(frozen=True)
class WorkspaceCone:
    """Constraint C for toe ``leg`` of round ``toe_round`` and the body of ``body_round`` (0: the
    start): three rows ``F x + g`` of :class:`Formulation` whose norm is at most the radius."""

    leg: int
    toe_round: int
    body_round: int


def variable_bounds(terrain: Terrain, rounds: int, q0: np.ndarray, steps: StepBounds, centers: np.ndarray,
                    radius: float) -> tuple[np.ndarray, np.ndarray]:
    """``lb <= x <= ub``: round ``j`` within ``j`` steps of the start (A, B), rotations within
    ``max_rotation``, each toe within its wall's extent and the legs' reach of the body, (n,) each."""
    step = steps.per_round()
    n = ROUND_SIZE * rounds
    lb, ub = np.zeros(n), np.zeros(n)
    walls = {}
    for wall in ("left", "right"):
        vertices = np.vstack([r.vertices for r in terrain.regions_on(wall)])
        walls[wall] = (vertices.min(axis=0), vertices.max(axis=0))
    reach = np.linalg.norm(centers, axis=1).max() + radius
    for j in range(1, rounds + 1):
        k = (j - 1) * ROUND_SIZE
        lb[k:k + ROUND_SIZE] = q0 - j * step
        ub[k:k + ROUND_SIZE] = q0 + j * step
        rot = steps.max_rotation
        lb[k + 3:k + 6] = np.maximum(lb[k + 3:k + 6], -rot)
        ub[k + 3:k + 6] = np.minimum(ub[k + 3:k + 6], rot)
        for leg in range(N_LEGS):
            low, high = walls[wall_of(leg)]
            idx = slice(k + 6 + 3 * leg, k + 9 + 3 * leg)
            com_low, com_high = lb[k:k + 3], ub[k:k + 3]
            lb[idx] = np.maximum.reduce([lb[idx], low, com_low - reach])
            ub[idx] = np.minimum.reduce([ub[idx], high, com_high + reach])
    return lb, ub


def step_rows(rounds: int, steps: StepBounds) -> tuple[sp.csr_matrix, np.ndarray]:
    """``|x_j - x_{j-1}| <= step`` for j >= 2 as ``G x <= h`` (j = 1 is in the bounds)."""
    step = steps.per_round()
    rows, cols, vals, h = [], [], [], []
    r = 0
    for j in range(2, rounds + 1):
        for k in range(ROUND_SIZE):
            a, b = (j - 1) * ROUND_SIZE + k, (j - 2) * ROUND_SIZE + k
            for sign in (1.0, -1.0):
                rows += [r, r]
                cols += [a, b]
                vals += [sign, -sign]
                h.append(step[k])
                r += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, ROUND_SIZE * rounds)), np.array(h)


def round_index(round_: int, part: slice) -> np.ndarray:
    """Indices in ``x`` of a part (:data:`COM`, :data:`RPY`, :data:`TOES`) of round ``round_`` (1..M)."""
    return (round_ - 1) * ROUND_SIZE + np.arange(ROUND_SIZE)[part]


def toe_index(round_: int, leg: int) -> np.ndarray:
    """Indices in ``x`` of toe ``leg``'s position in round ``round_`` (1..M), (3,)."""
    return (round_ - 1) * ROUND_SIZE + 6 + 3 * leg + np.arange(3)


def workspace_cones(rounds: int, centers: np.ndarray, q0: np.ndarray, interleaved: bool
                    ) -> tuple[list[WorkspaceCone], sp.csr_matrix, np.ndarray]:
    """Constraint C with the linearised rotation (eq. 9): the cones, and ``F``, ``g`` such that
    cone ``s`` is ``||F[3s:3s+3] x + g[3s:3s+3]|| <= radius``."""
    socs = []
    for j in range(1, rounds + 1):
        for leg in range(N_LEGS):
            socs.append(WorkspaceCone(leg, j, j))
            socs.append(WorkspaceCone(leg, j, j - 1))
            if interleaved and j < rounds:
                socs.append(WorkspaceCone(leg, j, j + 1))
    # toe - com - R(rpy) v  ==  toe - com - v - B rpy   (eq. 9: R(rpy) v = v + B rpy); per cone the
    # entries of the toe's +I, the body's -I and -B, each block row by row (its non-zeros)
    axes, ones = np.arange(3), np.ones(3)
    rotated = [np.nonzero(block) + (block[np.nonzero(block)],)
               for block in (-linearized_rotation_rows(v) for v in centers)]
    start_rotation = rotation_matrix(q0[RPY])
    rows, cols, vals = [], [], []
    g = np.zeros(3 * len(socs))
    for s_index, soc in enumerate(socs):
        base = 3 * s_index
        toe = toe_index(soc.toe_round, soc.leg)
        if soc.body_round >= 1:
            a, b, block = rotated[soc.leg]
            com, rpy = round_index(soc.body_round, COM), round_index(soc.body_round, RPY)
            rows.append(np.concatenate([base + axes, base + axes, base + a]))
            cols.append(np.concatenate([toe, com, rpy[b]]))
            vals.append(np.concatenate([ones, -ones, block]))
            g[base:base + 3] = -centers[soc.leg]
        else:   # the start's body is a constant: its rotation exact
            rows.append(base + axes)
            cols.append(toe)
            vals.append(ones)
            g[base:base + 3] = -q0[COM] - start_rotation @ centers[soc.leg]
    rows, cols, vals = (np.concatenate(parts) for parts in (rows, cols, vals))
    return socs, sp.csr_matrix((vals, (rows, cols)), shape=(3 * len(socs), ROUND_SIZE * rounds)), g


@dataclass(frozen=True, eq=False)
class CostTerms:
    """The cost as a weighted sum of squares ``sum_k w_k (S_k x + e_k)^2``, and the same as the
    quadratic ``x' P x + c' x + const``; ``step_column[k]`` is the column of x whose step from
    the round before term ``k`` charges (-1: a goal term)."""

    S: sp.csr_matrix
    e: np.ndarray
    w: np.ndarray
    step_column: np.ndarray
    P: sp.csc_matrix
    c: np.ndarray
    const: float


def cost_terms(rounds: int, q0: np.ndarray, goal: np.ndarray, weights: PostureWeights) -> CostTerms:
    """The cost of the module docstring: every round's step from the one before, and the last
    round's distance to ``goal`` (com, rpy, toes of the goal stance, (24,))."""
    w = weights
    rows, cols, vals, e, factors, stepped = [], [], [], [], [], []
    r = 0
    per_round = np.concatenate([w.com, w.rot, np.tile(w.toe, N_LEGS)])
    for j in range(1, rounds + 1):
        for k in range(ROUND_SIZE):
            if per_round[k] == 0:
                continue
            rows.append(r)
            cols.append((j - 1) * ROUND_SIZE + k)
            vals.append(1.0)
            if j >= 2:
                rows.append(r)
                cols.append((j - 2) * ROUND_SIZE + k)
                vals.append(-1.0)
                e.append(0.0)
            else:
                e.append(-q0[k])
            factors.append(per_round[k])
            stepped.append((j - 1) * ROUND_SIZE + k)
            r += 1
    goal_weights = np.concatenate([w.goal_body, w.goal_rot, np.tile(w.goal, N_LEGS)])
    for k in range(ROUND_SIZE):
        if goal_weights[k] == 0:
            continue
        rows.append(r)
        cols.append((rounds - 1) * ROUND_SIZE + k)
        vals.append(1.0)
        e.append(-goal[k])
        factors.append(goal_weights[k])
        stepped.append(-1)
        r += 1
    s = sp.csr_matrix((vals, (rows, cols)), shape=(r, ROUND_SIZE * rounds))
    e, factors = np.array(e), np.array(factors)
    sw = s.T.multiply(factors).tocsr()
    return CostTerms(s, e, factors, np.array(stepped, dtype=int), (sw @ s).tocsc(), 2 * sw @ e,
                     float(factors @ e**2))


@dataclass(frozen=True, eq=False)
class RegionChoices:
    """Constraint D: where each toe may stand.

    Attributes:
        region_rows: per region of the terrain, its rows ``A p <= b`` (edges, then the plane as
            two inequalities).
        candidates: the regions (indices into the terrain's) each (round, leg) may stand on.
        big_m: per (round, leg, region), the tightest big-M of each of the region's rows.
    """

    region_rows: list[tuple[np.ndarray, np.ndarray]]
    candidates: dict[tuple[int, int], list[int]]
    big_m: dict[tuple[int, int, int], np.ndarray]


def region_choices(terrain: Terrain, rounds: int, lb: np.ndarray, ub: np.ndarray) -> RegionChoices:
    """Candidate regions of each (round, toe), with the tightest big-M of each of their rows."""
    region_rows = []
    for region in terrain.regions:
        a, b = region.halfspaces()
        n, d = region.plane()
        region_rows.append((np.vstack([a, n, -n]), np.concatenate([b, [d, -d]])))
    # every toe's box of bounds against every region's rows at once: (round, leg, row) per region
    toes = np.arange(rounds * ROUND_SIZE).reshape(rounds, ROUND_SIZE)[:, TOES].reshape(rounds, N_LEGS, 1, 3)
    low, high = lb[toes], ub[toes]
    extremes = []
    for a, b in region_rows:
        row_max = np.where(a > 0, a * high, a * low).sum(axis=3) - b
        row_min = np.where(a > 0, a * low, a * high).sum(axis=3) - b
        extremes.append((row_max, np.any(row_min > 1e-9, axis=2)))
    candidates: dict[tuple[int, int], list[int]] = {}
    big_m: dict[tuple[int, int, int], np.ndarray] = {}
    for j in range(1, rounds + 1):
        for leg in range(N_LEGS):
            options = []
            for r, region in enumerate(terrain.regions):
                row_max, off = extremes[r]
                if region.wall != wall_of(leg) or off[j - 1, leg]:
                    continue  # another wall, or the toe's bounds keep it off this region
                options.append(r)
                big_m[(j, leg, r)] = np.maximum(row_max[j - 1, leg], 0.0)
            candidates[(j, leg)] = options
    return RegionChoices(region_rows, candidates, big_m)


@dataclass(frozen=True)
class ClearancePoint:
    """What a clearance row bounds: ``normal . point <= bound`` for the point ``kind`` (``"hip"``,
    ``"body"`` or ``"toe"``) of leg ``leg`` at round ``round`` (0: the start); the NLP rewrites
    the row with the exact rotation from it."""

    kind: str
    round: int
    leg: int
    normal: np.ndarray
    bound: float


@dataclass(frozen=True, eq=False)
class ClearanceRows:
    """Rows ``C x <= rhs`` that keep a leg clear of obstacles while its toe is on a region.

    Attributes:
        C, rhs: the rows, (k, n) and (k,).
        owner: per row, the (round, leg, region) whose choice makes it bind; elsewhere it is relaxed
            by ``big_m``.
        points: per row, the :class:`ClearancePoint` it bounds.
        big_m: per row, how much it must be relaxed to hold anywhere within the bounds, (k,).
        candidates: the region choices left once the regions whose rows fail at the start are
            removed.
    """

    C: sp.csr_matrix
    rhs: np.ndarray
    owner: list[tuple[int, int, int]]
    points: list[ClearancePoint]
    big_m: np.ndarray
    candidates: dict[tuple[int, int], list[int]]


def clearance_rows(terrain: Terrain, params: HexapodParams, start_toes: np.ndarray, q0: np.ndarray,
                   lb: np.ndarray, ub: np.ndarray, candidates: dict[tuple[int, int], list[int]]
                   ) -> ClearanceRows:
    """Leg clearance: for each (round ``j``, leg, candidate region ``r``) and each of the region's
    clearance half-spaces ``n . p <= d`` (:attr:`~planner.terrain.ContactRegion.clearance`), the
    gait's leg positions must lie inside it: the hip and the knee at bodies ``j-1`` (the step) and
    ``j`` (the push), bounded by ``hip + femur_length z`` (the knee is never higher), the body's
    cylinder, and the toe at rounds ``j-1`` (where the swing starts) and ``j``, each grown by its
    radius. Every such row is linear in x (the rotation linearised), so it then holds along the
    swing (a straight move at fixed body) and the push (a straight move of the body). Rows that
    hold anywhere within the variables' bounds are left out; a region with a row that fails
    everywhere within them (a constant one when its variables are all pinned) or at the start
    posture is removed from that toe's candidates in that round.
    """
    p = params
    hips = p.hip_positions()
    start_rotation = rotation_matrix(q0[RPY])

    def bound_of(kind, n, d):
        if kind == "toe":
            return d - p.toe_radius
        if kind == "hip":   # hip and knee: the knee is at most a femur above the hip
            return d - p.link_radius - max(n[2], 0.0) * p.femur_length
        # the body's cylinder: radius hip_radius, thickness body_thickness
        return d - p.hip_radius * np.linalg.norm(n[:2]) - p.body_thickness / 2 * abs(n[2])

    def half_spaces(r: int, leg: int) -> list:
        """Per clearance half-space of region ``r``: whether the toe's own row is needed, and per
        point kind the row's values in x, its right-hand side with the point in x (rounds >= 1)
        and with the point at the start (round 0, a constant), and the bound on the point; the same
        in every round."""
        key = (r, leg)
        if key not in memo:
            region, spaces = terrain.regions[r], []
            for n, d in zip(region.clearance[:, :3], region.clearance[:, 3]):
                bound = bound_of("toe", n, d)
                rows_of = {"toe": (n, bound, bound - n @ start_toes[leg], bound)}
                for kind in ("hip", "body"):
                    bound = bound_of(kind, n, d)
                    h = hips[leg] if kind == "hip" else np.zeros(3)
                    # n . (com + R(rpy) h) = n . (com + h + B rpy) under eq. 9
                    rows_of[kind] = (np.concatenate([n, n @ linearized_rotation_rows(h)]), bound - n @ h,
                                     bound - n @ (q0[COM] + start_rotation @ h), bound)
                toe_needed = np.max(region.vertices @ n) > rows_of["toe"][1] + 1e-12  # else implied
                spaces.append((n, toe_needed, rows_of))
            memo[key] = spaces
        return memo[key]

    memo: dict[tuple[int, int], list] = {}
    body_columns = np.concatenate([np.arange(ROUND_SIZE)[COM], np.arange(ROUND_SIZE)[RPY]])
    toe_columns = [toe_index(1, leg) for leg in range(N_LEGS)]
    # every candidate row, in order: (its (round, leg, region) choice, columns, values, rhs, point);
    # the rows at the start are constants that decide whether the region stays a candidate
    infeasible, entries = set(), []
    for (j, leg), options in candidates.items():
        for r in options:
            for n, toe_needed, rows_of in half_spaces(r, leg):
                kinds = [("hip", j - 1), ("hip", j), ("body", j - 1), ("body", j), ("toe", j - 1)]
                if toe_needed:
                    kinds.append(("toe", j))
                for kind, at in kinds:
                    v, rhs, rhs_at_start, bound = rows_of[kind]
                    if at == 0:
                        if not rhs_at_start >= -1e-9:
                            infeasible.add((j, leg, r))
                        continue
                    c = (at - 1) * ROUND_SIZE + (toe_columns[leg] if kind == "toe" else body_columns)
                    entries.append(((j, leg, r), c, v, rhs, (kind, at, leg, n, bound)))
    # which rows can bind within the bounds (the others hold anywhere), by row length at once
    binding = np.zeros(len(entries), dtype=bool)
    for width in (3, 6):
        picked = [k for k, entry in enumerate(entries) if len(entry[1]) == width]
        if not picked:
            continue
        c = np.array([entries[k][1] for k in picked])
        v = np.array([entries[k][2] for k in picked])
        rhs = np.array([entries[k][3] for k in picked])
        pinned = np.all(ub[c] - lb[c] <= 1e-12, axis=1)
        # a row that fails everywhere within the bounds (its least value above its bound; a
        # constant when all its variables are pinned) rules its region out for that toe and round
        least = np.where(v > 0, v * lb[c], v * ub[c]).sum(axis=1)
        for k in np.flatnonzero(least > rhs + 1e-9):
            infeasible.add(entries[picked[k]][0])
        reach = np.where(v > 0, v * ub[c], v * lb[c]).sum(axis=1)
        binding[np.array(picked)] = ~pinned & (reach > rhs + 1e-12)
    rows, owners, points = [], [], []
    for (choice, columns, values, bound, point), bind in zip(entries, binding):
        if bind and choice not in infeasible:
            rows.append((columns, values, bound))
            owners.append(choice)
            points.append(ClearancePoint(*point))
    kept = {key: [r for r in options if (*key, r) not in infeasible] for key, options in candidates.items()}
    n_x = len(lb)
    matrix = sp.csr_matrix(
        (np.concatenate([v for _, v, _ in rows]) if rows else np.zeros(0),
         (np.repeat(np.arange(len(rows)), [len(c) for c, _, _ in rows]).astype(int),
          np.concatenate([c for c, _, _ in rows]).astype(int) if rows else np.zeros(0, int))),
        shape=(len(rows), n_x))
    rhs = np.array([b for _, _, b in rows])
    row_max = matrix.maximum(0) @ ub + matrix.minimum(0) @ lb
    return ClearanceRows(matrix, rhs, owners, points, np.maximum(row_max - rhs, 0.0), kept)


@dataclass(frozen=True, eq=False)
class StartPosture:
    """Round 0 given explicitly instead of the terrain's start: a re-plan from a measured state.

    Attributes:
        com: body centre of mass, (3,) [m].
        rpy: body roll, pitch, yaw, (3,) [rad].
        toes: where each toe stands, world frame, (6, 3) [m].
        regions: the region each toe stands on, 6 names of the terrain's regions on its wall.
    """

    com: np.ndarray
    rpy: np.ndarray
    toes: np.ndarray
    regions: tuple[str, ...]

    def __post_init__(self) -> None:
        for name, shape in (("com", (3,)), ("rpy", (3,)), ("toes", (N_LEGS, 3))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise InvalidInputError(f"StartPosture.{name} must be finite numbers of shape {shape}, got "
                                        f"shape {value.shape}")
            object.__setattr__(self, name, value.copy())
        if len(self.regions) != N_LEGS:
            raise InvalidInputError(f"StartPosture.regions must name 6 regions, got {len(self.regions)}")
        object.__setattr__(self, "regions", tuple(str(r) for r in self.regions))

    def check_on(self, terrain: Terrain) -> None:
        """Raise :class:`InvalidInputError` unless each region is one of ``terrain``'s on its toe's wall."""
        names = {r.name: r.wall for r in terrain.regions}
        for leg, name in enumerate(self.regions):
            if names.get(name) != wall_of(leg):
                raise InvalidInputError(f"StartPosture: leg {LEG_NAMES[leg]} stands on {name!r}, which is "
                                        f"not a region of the {wall_of(leg)} wall of {terrain.name!r} "
                                        f"({sorted(n for n, w in names.items() if w == wall_of(leg))})")


# --- the problem every backend solves -----------------------------------------------------------


class Formulation:
    """The posture MICP as data: bounds, linear rows, cones, cost and region choices.

    Every backend (SCIP, the branch-and-bound, Gurobi, the NLP, the cvxpy baseline of the
    benchmark) reads this one object, so they all solve the same problem (the module docstring
    says which rows are which).
    """

    def __init__(self, terrain: Terrain, rounds: int, params: HexapodParams, steps: StepBounds,
                 weights: PostureWeights, interleaved: bool = False,
                 start: StartPosture | None = None) -> None:
        self.terrain, self.rounds, self.params = terrain, rounds, params
        self.steps, self.weights, self.interleaved = steps, weights, interleaved
        self.n = ROUND_SIZE * rounds
        """Continuous variables."""
        self.centers = params.workspace_centers()
        self.radius = params.workspace_radius
        self.given_start = start is not None
        """Whether round 0 was given (:class:`StartPosture`) rather than the terrain's start."""
        if start is None:
            start = nearest_footholds(terrain, terrain.start_com, np.zeros(3), params)
            self.start_toes, self.start_regions = start.toes, start.regions
            self.start_distances = start.distances
            start_com, start_rpy = terrain.start_com, np.zeros(3)
        else:
            start.check_on(terrain)
            start_com, start_rpy = start.com, start.rpy
            self.start_toes, self.start_regions = start.toes, start.regions
            centres = start_com + self.centers @ rotation_matrix(start_rpy).T
            self.start_distances = np.linalg.norm(start.toes - centres, axis=1)
        goal = nearest_footholds(terrain, terrain.goal_com, terrain.goal_rpy, params)
        self.goal_toes, self.goal_regions = goal.toes, goal.regions
        self.q0 = np.concatenate([start_com, start_rpy, self.start_toes.ravel()])
        """Round 0, the start posture, (24,)."""
        self.goal = np.concatenate([terrain.goal_com, terrain.goal_rpy, self.goal_toes.ravel()])
        """The goal posture the cost pulls the last round to, (24,)."""
        self.regions = terrain.regions
        self.lb, self.ub = variable_bounds(terrain, rounds, self.q0, steps, self.centers, self.radius)
        self.G, self.h = step_rows(rounds, steps)
        self.socs, self.F, self.g = workspace_cones(rounds, self.centers, self.q0, interleaved)
        cost = cost_terms(rounds, self.q0, self.goal, weights)
        self.S, self.e, self.w, self.step_column = cost.S, cost.e, cost.w, cost.step_column
        self.P, self.c, self.const = cost.P, cost.c, cost.const
        choices = region_choices(terrain, rounds, self.lb, self.ub)
        self.region_rows, self.big_m = choices.region_rows, choices.big_m
        clearance = clearance_rows(terrain, params, self.start_toes, self.q0, self.lb, self.ub,
                                   choices.candidates)
        self.candidates = clearance.candidates
        self.C, self.c_rhs, self.clearance_big_m = clearance.C, clearance.rhs, clearance.big_m
        self.clearance_owner, self.clearance_points = clearance.owner, clearance.points

    def index(self, round_: int, part: slice) -> np.ndarray:
        """Indices in x of a part (:data:`COM`, :data:`RPY`, :data:`TOES`) of round ``round_`` (1..M)."""
        return round_index(round_, part)

    def toe_index(self, round_: int, leg: int) -> np.ndarray:
        """Indices in x of toe ``leg`` in round ``round_`` (1..M), (3,)."""
        return toe_index(round_, leg)

    def is_mirror_symmetric(self, tol: float = 1e-9) -> bool:
        """Whether mirroring x -> -x (and left legs <-> right legs) maps the problem onto itself.

        Then, for any plan, its mirror image (roll kept, pitch and yaw negated) is a plan of the
        same cost, so ``sum_j pitch[j] >= 0`` keeps an optimum (it holds for the plan or for its
        mirror): a symmetry-breaking row the MICP backends add.
        """
        flip = np.array([-1.0, 1.0, 1.0])
        t = self.terrain
        if (abs(self.q0[0]) > tol or np.any(np.abs(self.q0[4:6]) > tol) or abs(t.goal_com[0]) > tol
                or np.any(np.abs(t.goal_rpy[1:]) > tol)):
            return False
        centers = self.centers
        if any(np.max(np.abs(centers[MIRROR_LEG[i]] - flip * centers[i])) > tol for i in range(N_LEGS)):
            return False
        for toes in (self.start_toes, self.goal_toes):
            if np.max(np.abs(toes[list(MIRROR_LEG)] - toes * flip)) > tol:
                return False
        for region in self.regions:
            mirrored = region.vertices * flip
            clearance = region.clearance * np.array([-1.0, 1.0, 1.0, 1.0])
            match = [r for r in self.regions if r.wall != region.wall and len(r.vertices) == len(mirrored)
                     and abs(r.mu - region.mu) <= tol and r.clearance.shape == clearance.shape
                     and np.allclose(r.clearance, clearance, atol=tol)
                     and all(np.min(np.linalg.norm(r.vertices - v, axis=1)) <= tol for v in mirrored)]
            if not match:
                return False
        return True

    @property
    def n_binary(self) -> int:
        """Binary variables: one per candidate region of each (round, toe) with a choice."""
        return sum(len(c) for c in self.candidates.values() if len(c) > 1)

    @property
    def n_constraints(self) -> int:
        """Linear rows (steps, region rows, one assignment row per choice, clearance) plus cones."""
        region_rows = sum(int(np.count_nonzero(m > 1e-12)) if len(self.candidates[(j, i)]) > 1
                          else len(m) for (j, i, r), m in self.big_m.items() if r in self.candidates[(j, i)])
        assignment_rows = sum(1 for c in self.candidates.values() if len(c) > 1)
        return self.G.shape[0] + region_rows + assignment_rows + len(self.socs) + self.C.shape[0]

    def cost_of(self, x: np.ndarray) -> float:
        return float(x @ (self.P @ x) + self.c @ x + self.const)

    def postures(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(com (M+1, 3), rpy (M+1, 3), toes (M+1, 6, 3)) from x, with the start as round 0."""
        full = np.vstack([self.q0, x.reshape(self.rounds, ROUND_SIZE)])
        return full[:, COM].copy(), full[:, RPY].copy(), full[:, TOES].reshape(-1, N_LEGS, 3).copy()

    def vector_of(self, com: np.ndarray, rpy: np.ndarray, toes: np.ndarray) -> np.ndarray:
        """``x`` of postures ``com`` (M+1, 3), ``rpy`` (M+1, 3), ``toes`` (M+1, 6, 3), start
        included (the inverse of :meth:`postures`)."""
        rounds = np.concatenate([com, rpy, np.reshape(toes, (len(com), -1))], axis=1)
        return rounds[1:self.rounds + 1].ravel()

    # --- checks before solving ---------------------------------------------------------------

    def precheck(self) -> tuple[Status, str] | None:
        """``(status, reason)`` when the problem cannot have a plan, else None."""
        # A given start (measured) stands where it stands: only the terrain's start is checked.
        far = np.flatnonzero(self.start_distances > self.radius + 1e-9) if not self.given_start else []
        if len(far):
            legs = ", ".join(f"{LEG_NAMES[i]} ({self.start_distances[i]:.3f} m)" for i in far)
            return (Status.NO_CONTACT,
                    f"at the start posture no contact region is within the workspace "
                    f"(radius {self.radius:.3f} m) of leg(s) {legs}; move start_com closer to the "
                    "walls or add regions there")
        for (j, leg), options in self.candidates.items():
            if not options:
                return (Status.NO_CONTACT,
                        f"round {j}: no region of the {wall_of(leg)} wall is within leg "
                        f"{LEG_NAMES[leg]}'s step bounds from its start toe while keeping the leg "
                        "clear of obstacles; add regions or rounds")
        if self.given_start:   # a re-plan: the goal is a cost, the plan gets as near as it can
            return None
        step = self.steps.per_round()
        needed = np.abs(self.goal - self.q0) / step
        worst = int(np.argmax(needed))
        rounds_needed = int(np.ceil(needed[worst] - 1e-9))
        if rounds_needed > self.rounds:
            names = ["com x", "com y", "com z", "roll", "pitch", "yaw"] + [
                f"toe {LEG_NAMES[i]} {a}" for i in range(N_LEGS) for a in "xyz"]
            unit = "rad" if 3 <= worst < 6 else "m"
            return (Status.UNREACHABLE_GOAL,
                    f"the goal is {abs(self.goal[worst] - self.q0[worst]):.3f} {unit} away in "
                    f"{names[worst]}, but {self.rounds} rounds of at most {step[worst]:.3f} {unit} reach "
                    f"only {self.rounds * step[worst]:.3f} {unit}; plan at least {rounds_needed} rounds "
                    "or raise the step bounds")
        return None

    def infeasible_reason(self) -> str:
        """Why no plan exists, in words, when a solver proves the MICP infeasible."""
        return (f"no sequence of {self.rounds} postures keeps every toe on a contact region within the "
                "step bounds and the legs' workspaces (constraints A-D); the walls may be out of reach, "
                "or more rounds or larger step bounds are needed")
