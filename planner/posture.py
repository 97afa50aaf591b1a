"""The posture planner (paper section IV-A): M rounds of body pose and toe positions to a goal.

Decision variables, for each round ``j = 1..M`` (round 0 is the given start posture): the body's
centre of mass ``com[j]`` (3) [m], its roll, pitch, yaw ``rpy[j]`` (3) [rad], and the six toe
positions ``toes[j, i]`` (3 each) [m], all in the world frame; plus, in the MICP, one binary
``H[j, i, r]`` per round, toe and region ``r`` of that toe's wall.

Constraints (paper constraints A-D, DESIGN §4):

- **step bounds** (A, B), componentwise and linear:
  ``|com[j] - com[j-1]| <= com_step``, ``|rpy[j] - rpy[j-1]| <= rpy_step``,
  ``|toes[j, i] - toes[j-1, i]| <= toe_step``; and ``|rpy[j]| <= max_rotation``.
- **workspace** (C), a second-order cone around each leg's workspace centre:
  ``||toes[j, i] - com[b] - R(rpy[b]) v_i|| <= workspace_radius`` where ``v_i`` and the radius
  come from :class:`~planner.robot.HexapodParams` and ``R`` is linearised (eq. 9) in the MICP and
  exact in the NLP. The body round ``b`` is explained under *gait* below. The linearised ``R``
  is not orthogonal (``|R v| = |v| sqrt(1 + |Theta x v|^2 / |v|^2)``), so an MICP plan checked
  with the exact rotation may leave a ball by a few mm at 6 deg (the ball keeps
  ``workspace_margin`` from the leg's true reach); ``method="nlp"`` removes that error.
- **contact regions** (D): each toe lies in exactly one region of its own wall, on the region's
  plane and inside its polygon, chosen by the binaries through a big-M formulation whose M is
  computed per region and per row from the variables' bounds (the tightest valid value). Walls
  with a single region need no binary.

Gait (how postures ``j-1 -> j`` are executed, which the gait module must follow): one leg at a
time, each toe is lifted from ``toes[j-1, i]`` and placed at ``toes[j, i]`` while the body stays
at pose ``j-1``; once all six legs have stepped, the body is pushed from pose ``j-1`` to pose ``j``
along the straight line in (com, rpy), e.g. in six equal pushes. Hence every toe of round ``j``
must lie in the workspace of the body of round ``j-1`` *and* of round ``j``: with the linearised
rotation the workspace condition is jointly convex in (toe, com, rpy), so it then holds at every
intermediate push. With ``interleaved=True`` the toe of round ``j`` must also be in the workspace
of the body of round ``j+1``, which makes any interleaving of leg steps and partial body pushes
within a round feasible (the paper's "lift one leg, push the body, lift the next leg" gait), at
the price of a tighter problem.

Cost (paper IV-A): ``(q[M] - q_g)^T W_g (q[M] - q_g) + sum_{j=1..M} (J_COM + J_ROT + J_S)`` with
``q`` the 18 toe coordinates and ``q_g`` the nominal stance at the goal (:func:`nominal_stance`);
we add the final body's distance to the terrain's ``goal_com`` and ``goal_rpy`` to that goal term
(weights ``goal_body``, ``goal_rot``), or the last body may lag below its toes;
and the shifting costs ``J_COM = dcom^T W_COM dcom``, ``J_ROT = drpy^T W_ROT drpy``,
``J_S = sum_i dtoe_i^T W_S dtoe_i`` over every round's step (the paper's sum stops at M-1; we
also charge the last step, so that the last round does not jump). Weights are in
:class:`PostureWeights`.

Solvers: ``solver="scip"`` (default) builds the MICP directly in SCIP through pyscipopt (one
epigraph variable per squared cost term, which SCIP's outer approximation needs);
``solver="bnb"`` is this module's own branch-and-bound over region assignments with Clarabel
solving each node's convex relaxation (:func:`solve_bnb`), the fast path (obstacle, 8 rounds:
proven optimal in ~0.3-0.4 s against ~8-12 s for SCIP); ``solver="gurobi"`` uses gurobipy only
when asked for, and raises :class:`SolverUnavailableError` without a licence that holds the
problem. ``method="nlp"`` re-solves the postures with exact rotations by CasADi + IPOPT for a fixed
region assignment (:mod:`planner.posture_nlp`). When the problem is mirror-symmetric (x -> -x,
left <-> right legs, see :meth:`Formulation.is_mirror_symmetric`) both MICP solvers add the valid
symmetry-breaking row ``sum_j pitch[j] >= 0``.
"""

from __future__ import annotations

import functools
import itertools
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from planner.errors import InvalidInputError, SolverUnavailableError
from planner.robot import LEFT_LEGS, LEG_NAMES, N_LEGS, HexapodParams, rotation_matrix, skew
from planner.terrain import ContactRegion, Terrain

ROUND_SIZE = 6 + 3 * N_LEGS
"""Continuous variables per round: com (3), rpy (3), six toes (18)."""
_COM, _RPY, _TOES = slice(0, 3), slice(3, 6), slice(6, ROUND_SIZE)

SOLVERS = ("scip", "bnb", "gurobi")
METHODS = ("micp", "nlp")


def _wall_of(leg: int) -> str:
    return "left" if leg in LEFT_LEGS else "right"


def _vector3(value, name: str, positive: bool = True) -> np.ndarray:
    array = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(array)) or (positive and np.any(array <= 0)):
        raise InvalidInputError(f"{name} must be three positive finite numbers, got {value}")
    return array


@dataclass(frozen=True)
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


@dataclass(frozen=True)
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


@dataclass(frozen=True, eq=False)
class PosturePlan:
    """The posture planner's result, a value (DESIGN §7).

    Attributes:
        found: whether ``com``, ``rpy``, ``toes`` and ``regions`` hold a feasible plan.
        status: ``"optimal"``, ``"feasible"`` (a plan, optimality not proven within the limits),
            ``"infeasible"``, ``"unreachable_goal"``, ``"no_contact"``, ``"time_limit"``,
            ``"solver_error"``.
        reason: why nothing was found, or what limited the result; ``""`` when optimal.
        method: ``"micp"`` or ``"nlp"``.
        solver: ``"scip"``, ``"bnb"``, ``"gurobi"`` or ``"ipopt"``.
        cost: objective value of the plan (``nan`` when not found).
        gap: relative optimality gap proven by the solver (0 for the NLP's local optimum,
            ``inf`` when unknown).
        solve_time: wall time of the whole call, set-up included [s].
        n_continuous, n_binary, n_constraints: problem sizes (the paper's Table II counts).
        com: COM per round including the start, shape (M+1, 3) [m].
        rpy: roll, pitch, yaw per round including the start, shape (M+1, 3) [rad].
        toes: toe positions per round including the start, shape (M+1, 6, 3) [m].
        regions: the region name of each toe in each round, M+1 tuples of 6 names.
        goal_toes: the goal stance q_g, shape (6, 3) [m].
    """

    found: bool
    status: str
    reason: str
    method: str
    solver: str
    cost: float
    gap: float
    solve_time: float
    n_continuous: int
    n_binary: int
    n_constraints: int
    com: np.ndarray
    rpy: np.ndarray
    toes: np.ndarray
    regions: tuple[tuple[str, ...], ...]
    goal_toes: np.ndarray
    time_to_first: float = float("nan")
    """Time at which the solver held its first plan within 1 % of the returned cost [s]."""

    @property
    def rounds(self) -> int:
        """M, the number of planned rounds."""
        return len(self.com) - 1

    @property
    def goal_distance(self) -> float:
        """Largest distance of a final toe from its goal position [m] (the goal is a cost, not a
        constraint: a found plan may stop short of it when the rounds do not suffice)."""
        return float(np.max(np.linalg.norm(self.toes[-1] - self.goal_toes, axis=1)))


# --- the start and goal stances -----------------------------------------------------------------


@functools.lru_cache(maxsize=4096)
def _halfspaces(region: ContactRegion) -> tuple[np.ndarray, np.ndarray]:
    """``region.halfspaces()``, computed once per region (regions are immutable)."""
    return region.halfspaces()


def _closest_point_in_region(region: ContactRegion, point: np.ndarray) -> np.ndarray:
    """The point of the (convex, planar) region closest to ``point`` (3,) [m]."""
    n, d = region.plane()
    projected = point - (n @ point - d) * n
    a, b = _halfspaces(region)
    if np.all(a @ projected - b <= 1e-12):
        return projected
    best, best_distance = None, np.inf
    vertices = region.vertices
    for start, end in zip(vertices, np.roll(vertices, -1, axis=0)):
        edge = end - start
        t = np.clip((projected - start) @ edge / (edge @ edge), 0.0, 1.0)
        candidate = start + t * edge
        distance = np.linalg.norm(candidate - projected)
        if distance < best_distance:
            best, best_distance = candidate, distance
    return best


def nominal_stance(terrain: Terrain, com, rpy=(0.0, 0.0, 0.0), params: HexapodParams | None = None
                   ) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """Toes at the workspace centres, moved to the nearest point of a region of each leg's wall.

    Args:
        terrain: the walls.
        com: body centre of mass, (3,) [m].
        rpy: body roll, pitch, yaw, (3,) [rad] (exact rotation).
        params: the robot; default :class:`HexapodParams`.

    Returns:
        ``(toes, region_names, distances)``: toe positions (6, 3) [m], the region of each, and each
        toe's distance from its workspace centre (6,) [m]; a leg whose distance exceeds
        ``params.workspace_radius`` cannot reach its wall from this body pose.
    """
    params = params if params is not None else HexapodParams()
    com = np.asarray(com, dtype=float)
    centers = com + params.workspace_centers() @ rotation_matrix(rpy).T
    toes, names, distances = np.zeros((N_LEGS, 3)), [], np.zeros(N_LEGS)
    for leg in range(N_LEGS):
        best = None
        for region in terrain.regions_on(_wall_of(leg)):
            point = _closest_point_in_region(region, centers[leg])
            distance = np.linalg.norm(point - centers[leg])
            if best is None or distance < best[0] - 1e-12:
                best = (distance, point, region.name)
        distances[leg], toes[leg], name = best
        names.append(name)
    return toes, tuple(names), distances


# --- the formulation, shared by every backend ---------------------------------------------------


@dataclass
class _Soc:
    """``||F x + g|| <= rho`` for toe ``leg`` of round ``toe_round`` and the body of ``body_round``."""

    leg: int
    toe_round: int
    body_round: int


class Formulation:
    """The posture MICP as data: bounds, linear rows, cones, cost and region choices.

    Every backend (SCIP, the branch-and-bound, Gurobi, the cvxpy baseline of the benchmark, the
    NLP) reads this one object, so they all solve the same problem. ``x`` stacks the rounds
    ``1..M``, each ``[com (3), rpy (3), toe LF (3), ..., toe RB (3)]``.
    """

    def __init__(self, terrain: Terrain, rounds: int, params: HexapodParams, steps: StepBounds,
                 weights: PostureWeights, interleaved: bool = False) -> None:
        self.terrain, self.rounds, self.params = terrain, rounds, params
        self.steps, self.weights, self.interleaved = steps, weights, interleaved
        self.n = ROUND_SIZE * rounds
        self.centers = params.workspace_centers()
        self.radius = params.workspace_radius
        self.start_toes, self.start_regions, self.start_distances = nominal_stance(
            terrain, terrain.start_com, np.zeros(3), params)
        self.goal_toes, self.goal_regions, _ = nominal_stance(
            terrain, terrain.goal_com, terrain.goal_rpy, params)
        self.q0 = np.concatenate([terrain.start_com, np.zeros(3), self.start_toes.ravel()])
        self.regions = terrain.regions
        self._bounds()
        self._step_rows()
        self._cones()
        self._cost()
        self._choices()
        self._clearance()

    # indices into x
    def index(self, round_: int, part: slice) -> np.ndarray:
        """Indices in x of a part (``_COM``, ``_RPY``, ``_TOES``) of round ``round_`` (1..M)."""
        return (round_ - 1) * ROUND_SIZE + np.arange(ROUND_SIZE)[part]

    def toe_index(self, round_: int, leg: int) -> np.ndarray:
        return (round_ - 1) * ROUND_SIZE + 6 + 3 * leg + np.arange(3)

    def _bounds(self) -> None:
        step = np.concatenate([self.steps.com, self.steps.rpy, np.tile(self.steps.toe, N_LEGS)])
        lb, ub = np.zeros(self.n), np.zeros(self.n)
        walls = {}
        for wall in ("left", "right"):
            vertices = np.vstack([r.vertices for r in self.terrain.regions_on(wall)])
            walls[wall] = (vertices.min(axis=0), vertices.max(axis=0))
        reach = np.linalg.norm(self.centers, axis=1).max() + self.radius
        for j in range(1, self.rounds + 1):
            k = (j - 1) * ROUND_SIZE
            lb[k:k + ROUND_SIZE] = self.q0 - j * step
            ub[k:k + ROUND_SIZE] = self.q0 + j * step
            rot = self.steps.max_rotation
            lb[k + 3:k + 6] = np.maximum(lb[k + 3:k + 6], -rot)
            ub[k + 3:k + 6] = np.minimum(ub[k + 3:k + 6], rot)
            for leg in range(N_LEGS):
                low, high = walls[_wall_of(leg)]
                idx = slice(k + 6 + 3 * leg, k + 9 + 3 * leg)
                com_low, com_high = lb[k:k + 3], ub[k:k + 3]
                lb[idx] = np.maximum.reduce([lb[idx], low, com_low - reach])
                ub[idx] = np.minimum.reduce([ub[idx], high, com_high + reach])
        self.lb, self.ub = lb, ub

    def _step_rows(self) -> None:
        """``|x_j - x_{j-1}| <= step`` for j >= 2 as ``G x <= h`` (j = 1 is in the bounds)."""
        step = np.concatenate([self.steps.com, self.steps.rpy, np.tile(self.steps.toe, N_LEGS)])
        rows, cols, vals, h = [], [], [], []
        r = 0
        for j in range(2, self.rounds + 1):
            for k in range(ROUND_SIZE):
                a, b = (j - 1) * ROUND_SIZE + k, (j - 2) * ROUND_SIZE + k
                for sign in (1.0, -1.0):
                    rows += [r, r]
                    cols += [a, b]
                    vals += [sign, -sign]
                    h.append(step[k])
                    r += 1
        self.G = sp.csr_matrix((vals, (rows, cols)), shape=(r, self.n))
        self.h = np.array(h)

    def _cones(self) -> None:
        """Workspace cones with the linearised rotation: ``||F x + g|| <= radius`` each (3 rows)."""
        socs = []
        for j in range(1, self.rounds + 1):
            for leg in range(N_LEGS):
                socs.append(_Soc(leg, j, j))
                socs.append(_Soc(leg, j, j - 1))
                if self.interleaved and j < self.rounds:
                    socs.append(_Soc(leg, j, j + 1))
        self.socs = socs
        rows, cols, vals = [], [], []
        g = np.zeros(3 * len(socs))
        for s_index, soc in enumerate(socs):
            base = 3 * s_index
            v = self.centers[soc.leg]
            # toe - com - v - rpy x v  ==  toe - com - v + skew(v) rpy
            terms = [(self.toe_index(soc.toe_round, soc.leg), np.eye(3))]
            if soc.body_round >= 1:
                terms += [(self.index(soc.body_round, _COM), -np.eye(3)),
                          (self.index(soc.body_round, _RPY), skew(v))]
                g[base:base + 3] = -v
            else:
                g[base:base + 3] = -self.q0[_COM] - v
            for idx, block in terms:
                for a in range(3):
                    for b in range(3):
                        if block[a, b] != 0.0:
                            rows.append(base + a)
                            cols.append(idx[b])
                            vals.append(block[a, b])
        self.F = sp.csr_matrix((vals, (rows, cols)), shape=(3 * len(socs), self.n))
        self.g = g

    def _cost(self) -> None:
        """Cost as a weighted sum of squares ``sum_k w_k (S_k x + e_k)^2``."""
        w = self.weights
        rows, cols, vals, e, weights = [], [], [], [], []
        r = 0
        per_round = np.concatenate([w.com, w.rot, np.tile(w.toe, N_LEGS)])
        for j in range(1, self.rounds + 1):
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
                    e.append(-self.q0[k])
                weights.append(per_round[k])
                r += 1
        goal = np.concatenate([self.terrain.goal_com, self.terrain.goal_rpy, self.goal_toes.ravel()])
        goal_weights = np.concatenate([w.goal_body, w.goal_rot, np.tile(w.goal, N_LEGS)])
        for k in range(ROUND_SIZE):
            if goal_weights[k] == 0:
                continue
            rows.append(r)
            cols.append((self.rounds - 1) * ROUND_SIZE + k)
            vals.append(1.0)
            e.append(-goal[k])
            weights.append(goal_weights[k])
            r += 1
        self.S = sp.csr_matrix((vals, (rows, cols)), shape=(r, self.n))
        self.e, self.w = np.array(e), np.array(weights)
        sw = self.S.T.multiply(self.w).tocsr()
        self.P = (sw @ self.S).tocsc()            # cost = x' P x + c' x + const
        self.c = 2 * sw @ self.e
        self.const = float(self.w @ self.e**2)

    def _choices(self) -> None:
        """Candidate regions of each (round, toe), with the tightest big-M of each of their rows."""
        self.region_rows = []
        for region in self.regions:
            a, b = _halfspaces(region)
            n, d = region.plane()
            self.region_rows.append((np.vstack([a, n, -n]), np.concatenate([b, [d, -d]])))
        self.candidates: dict[tuple[int, int], list[int]] = {}
        self.big_m: dict[tuple[int, int, int], np.ndarray] = {}
        for j in range(1, self.rounds + 1):
            for leg in range(N_LEGS):
                idx = self.toe_index(j, leg)
                low, high = self.lb[idx], self.ub[idx]
                options = []
                for r, region in enumerate(self.regions):
                    if region.wall != _wall_of(leg):
                        continue
                    a, b = self.region_rows[r]
                    row_max = np.where(a > 0, a * high, a * low).sum(axis=1) - b
                    row_min = np.where(a > 0, a * low, a * high).sum(axis=1) - b
                    if np.any(row_min > 1e-9):
                        continue  # the toe's bounds keep it off this region
                    options.append(r)
                    self.big_m[(j, leg, r)] = np.maximum(row_max, 0.0)
                self.candidates[(j, leg)] = options

    def _clearance(self) -> None:
        """Rows ``C x <= c_rhs`` that keep a leg clear of obstacles while its toe is on a region.

        For each (round ``j``, leg, candidate region ``r``) and each of the region's clearance
        half-spaces ``n . p <= d`` (:attr:`~planner.terrain.ContactRegion.clearance`), the gait's
        leg positions must lie inside it: the hip and the knee at bodies ``j-1`` (the step) and
        ``j`` (the push), bounded by ``hip + femur_length z`` (the knee is never higher), the
        body's cylinder, and the toe at rounds ``j-1`` (where the swing starts) and ``j``, each
        grown by its radius. Every such row is linear in x (the rotation linearised), so it then
        holds along the swing (a straight move at fixed body) and the push (a straight move of
        the body). Row ``k`` belongs to ``clearance_owner[k] = (j, leg, r)`` and binds only when
        that toe is on ``r`` (big-M ``clearance_big_m[k]`` otherwise); ``clearance_points[k] =
        (kind, round, leg, n, bound)`` says which point it bounds (``n . point <= bound``, kind
        ``"hip"``, ``"body"`` or ``"toe"``), for the NLP's exact rotation. Rows that hold
        anywhere within the variables' bounds are left out; a region whose rows fail at the
        start posture is removed from that toe's candidates.
        """
        p = self.params
        hips = p.hip_positions()

        def bound_of(kind, n, d):
            if kind == "toe":
                return d - p.toe_radius
            if kind == "hip":   # hip and knee: the knee is at most a femur above the hip
                return d - p.link_radius - max(n[2], 0.0) * p.femur_length
            # the body's cylinder: radius hip_radius, thickness body_thickness
            return d - p.hip_radius * np.linalg.norm(n[:2]) - p.body_thickness / 2 * abs(n[2])

        def linear_row(kind, at, leg, n, bound):
            """(columns, values, rhs) of ``n . point <= bound`` in x, the start's constants moved right."""
            if kind == "toe":
                if at == 0:
                    return np.zeros(0, int), np.zeros(0), bound - n @ self.start_toes[leg]
                return self.toe_index(at, leg), n, bound
            h = hips[leg] if kind == "hip" else np.zeros(3)
            # n . (com + h + rpy x h), with rpy x h = -skew(h) rpy
            if at == 0:
                return np.zeros(0, int), np.zeros(0), bound - n @ (self.q0[_COM] + h)
            return (np.concatenate([self.index(at, _COM), self.index(at, _RPY)]),
                    np.concatenate([n, -(n @ skew(h))]), bound - n @ h)

        rows, owners, points = [], [], []
        for (j, leg), options in self.candidates.items():
            keep = []
            for r in options:
                region, feasible, found = self.regions[r], True, []
                for n, d in zip(region.clearance[:, :3], region.clearance[:, 3]):
                    kinds = [("hip", j - 1), ("hip", j), ("body", j - 1), ("body", j), ("toe", j - 1)]
                    if np.max(region.vertices @ n) > bound_of("toe", n, d) + 1e-12:
                        kinds.append(("toe", j))   # not implied by the region itself
                    for kind, at in kinds:
                        bound = bound_of(kind, n, d)
                        c, v, rhs = linear_row(kind, at, leg, n, bound)
                        if len(c) and np.all(self.ub[c] - self.lb[c] <= 1e-12):   # pinned: a constant
                            c, v, rhs = c[:0], v[:0], rhs - v @ self.lb[c]
                        if not len(c):
                            feasible &= rhs >= -1e-9
                        elif np.where(v > 0, v * self.ub[c], v * self.lb[c]).sum() > rhs + 1e-12:
                            found.append(((c, v, rhs), (kind, at, leg, n, bound)))
                        # else: holds anywhere within the bounds
                if feasible:
                    keep.append(r)
                    for row, point in found:
                        rows.append(row)
                        owners.append((j, leg, r))
                        points.append(point)
            self.candidates[(j, leg)] = keep
        self.C = sp.csr_matrix(
            (np.concatenate([v for _, v, _ in rows]) if rows else np.zeros(0),
             (np.repeat(np.arange(len(rows)), [len(c) for c, _, _ in rows]).astype(int),
              np.concatenate([c for c, _, _ in rows]).astype(int) if rows else np.zeros(0, int))),
            shape=(len(rows), self.n))
        self.c_rhs = np.array([rhs for _, _, rhs in rows])
        self.clearance_owner, self.clearance_points = owners, points
        row_max = self.C.maximum(0) @ self.ub + self.C.minimum(0) @ self.lb
        self.clearance_big_m = np.maximum(row_max - self.c_rhs, 0.0)

    def is_mirror_symmetric(self, tol: float = 1e-9) -> bool:
        """Whether mirroring x -> -x (and left legs <-> right legs) maps the problem onto itself.

        Then, for any plan, its mirror image (roll kept, pitch and yaw negated) is a plan of the
        same cost, so ``sum_j pitch[j] >= 0`` keeps an optimum (it holds for the plan or for its
        mirror): a symmetry-breaking row for the branch-and-bound.
        """
        flip = np.array([-1.0, 1.0, 1.0])
        t = self.terrain
        if abs(t.start_com[0]) > tol or abs(t.goal_com[0]) > tol or np.any(np.abs(t.goal_rpy[1:]) > tol):
            return False
        centers = self.centers
        mirror_leg = {0: 3, 1: 4, 2: 5, 3: 0, 4: 1, 5: 2}
        if any(np.max(np.abs(centers[mirror_leg[i]] - flip * centers[i])) > tol for i in range(N_LEGS)):
            return False
        for toes in (self.start_toes, self.goal_toes):
            if np.max(np.abs(toes[[mirror_leg[i] for i in range(N_LEGS)]] - toes * flip)) > tol:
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
        return sum(len(c) for c in self.candidates.values() if len(c) > 1)

    @property
    def n_constraints(self) -> int:
        """Linear rows (steps, region rows, one assignment row per choice) plus cones."""
        region_rows = sum(int(np.count_nonzero(m > 1e-12)) if len(self.candidates[(j, i)]) > 1
                          else len(m) for (j, i, r), m in self.big_m.items() if r in self.candidates[(j, i)])
        assignment_rows = sum(1 for c in self.candidates.values() if len(c) > 1)
        return self.G.shape[0] + region_rows + assignment_rows + len(self.socs) + self.C.shape[0]

    def cost_of(self, x: np.ndarray) -> float:
        return float(x @ (self.P @ x) + self.c @ x + self.const)

    def postures(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(com (M+1, 3), rpy (M+1, 3), toes (M+1, 6, 3)) from x, with the start as round 0."""
        full = np.vstack([self.q0, x.reshape(self.rounds, ROUND_SIZE)])
        return full[:, _COM].copy(), full[:, _RPY].copy(), full[:, _TOES].reshape(-1, N_LEGS, 3).copy()

    # --- checks before solving ---------------------------------------------------------------

    def precheck(self) -> tuple[str, str] | None:
        """``(status, reason)`` when the problem cannot have a plan, else None."""
        far = np.flatnonzero(self.start_distances > self.radius + 1e-9)
        if far.size:
            legs = ", ".join(f"{LEG_NAMES[i]} ({self.start_distances[i]:.3f} m)" for i in far)
            return ("no_contact",
                    f"at the start posture no contact region is within the workspace "
                    f"(radius {self.radius:.3f} m) of leg(s) {legs}; move start_com closer to the "
                    "walls or add regions there")
        for (j, leg), options in self.candidates.items():
            if not options:
                return ("no_contact",
                        f"round {j}: no region of the {_wall_of(leg)} wall is within leg "
                        f"{LEG_NAMES[leg]}'s step bounds from its start toe while keeping the leg "
                        "clear of obstacles; add regions or rounds")
        goal = np.concatenate([self.terrain.goal_com, self.terrain.goal_rpy, self.goal_toes.ravel()])
        step = np.concatenate([self.steps.com, self.steps.rpy, np.tile(self.steps.toe, N_LEGS)])
        needed = np.abs(goal - self.q0) / step
        worst = int(np.argmax(needed))
        rounds_needed = int(np.ceil(needed[worst] - 1e-9))
        if rounds_needed > self.rounds:
            names = ["com x", "com y", "com z", "roll", "pitch", "yaw"] + [
                f"toe {LEG_NAMES[i]} {a}" for i in range(N_LEGS) for a in "xyz"]
            unit = "rad" if 3 <= worst < 6 else "m"
            return ("unreachable_goal",
                    f"the goal is {abs(goal[worst] - self.q0[worst]):.3f} {unit} away in {names[worst]}, "
                    f"but {self.rounds} rounds of at most {step[worst]:.3f} {unit} reach only "
                    f"{self.rounds * step[worst]:.3f} {unit}; plan at least {rounds_needed} rounds or "
                    "raise the step bounds")
        return None


# --- the planner --------------------------------------------------------------------------------


class PosturePlanner:
    """Plans M postures from a terrain's start to its goal (paper IV-A); see the module docstring.

    Args:
        params: the robot (workspace centres and radius come from it).
        steps: step bounds between rounds.
        weights: cost weights.
        interleaved: also keep each toe in the workspace of the next round's body, so that leg
            steps and body pushes may interleave within a round (stricter).
    """

    def __init__(self, params: HexapodParams | None = None, steps: StepBounds | None = None,
                 weights: PostureWeights | None = None, interleaved: bool = False) -> None:
        self.params = params if params is not None else HexapodParams()
        self.steps = steps if steps is not None else StepBounds()
        self.weights = weights if weights is not None else PostureWeights()
        self.interleaved = bool(interleaved)

    def formulation(self, terrain: Terrain, rounds: int) -> Formulation:
        """The problem as data (what every backend solves)."""
        if not isinstance(terrain, Terrain):
            raise InvalidInputError(f"terrain must be a planner.Terrain, got {type(terrain).__name__}")
        if not isinstance(rounds, (int, np.integer)) or isinstance(rounds, bool) or rounds < 1:
            raise InvalidInputError(f"rounds must be a positive integer, got {rounds!r}")
        return Formulation(terrain, int(rounds), self.params, self.steps, self.weights, self.interleaved)

    def plan(self, terrain: Terrain, rounds: int, method: str = "micp", solver: str = "scip",
             rel_gap: float = 1e-4, time_limit: float = 60.0, assignment=None,
             warm_start: PosturePlan | None = None) -> PosturePlan:
        """Plan ``rounds`` postures on ``terrain``.

        Args:
            terrain: walls, start and goal.
            rounds: M, the number of rounds to plan.
            method: ``"micp"`` (linearised rotation, regions chosen) or ``"nlp"`` (exact rotation,
                regions given by ``assignment`` or, when None, by solving the MICP first).
            solver: MICP solver, ``"scip"``, ``"bnb"`` or ``"gurobi"`` (see the module docstring).
            rel_gap: relative optimality gap at which the MICP stops (proven).
            time_limit: wall-time limit of the solver [s]; the result says when it was hit.
            assignment: for the NLP, the region name of each toe in rounds 1..M, M tuples of 6.
            warm_start: a previous plan of the same problem used as the MICP's first incumbent.
        """
        start = time.perf_counter()
        if method not in METHODS:
            raise InvalidInputError(f"method must be one of {METHODS}, got {method!r}")
        if solver not in SOLVERS:
            raise InvalidInputError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if not np.isfinite(rel_gap) or not 0 <= rel_gap < 1:
            raise InvalidInputError(f"rel_gap must be in [0, 1), got {rel_gap}")
        if not np.isfinite(time_limit) or time_limit <= 0:
            raise InvalidInputError(f"time_limit must be positive [s], got {time_limit}")
        form = self.formulation(terrain, rounds)
        if method == "nlp" and assignment is not None:
            region_choice_from_names(form, assignment)  # misuse raises before any check or solve
        blocked = form.precheck()
        if blocked is not None:
            return not_found(form, blocked[0], blocked[1], method, solver, start)
        if method == "nlp":
            from planner.posture_nlp import solve_nlp

            if assignment is None:
                micp = self.plan(terrain, rounds, "micp", solver, rel_gap, time_limit)
                if not micp.found:
                    return micp
                assignment, guess = micp.regions[1:], micp
            else:
                guess = warm_start
            return solve_nlp(form, assignment, guess, time_limit, start)
        if solver == "scip":
            return solve_scip(form, rel_gap, time_limit, warm_start, start)
        if solver == "gurobi":
            return solve_gurobi(form, rel_gap, time_limit, warm_start, start)
        return solve_bnb(form, rel_gap, time_limit, start)


def not_found(form: Formulation, status: str, reason: str, method: str, solver: str, start: float
               ) -> PosturePlan:
    """A not-found :class:`PosturePlan` carrying ``status`` and ``reason``."""
    m = form.rounds
    return PosturePlan(
        found=False, status=status, reason=reason, method=method, solver=solver, cost=float("nan"),
        gap=float("inf"), solve_time=time.perf_counter() - start, n_continuous=form.n,
        n_binary=form.n_binary, n_constraints=form.n_constraints,
        com=np.full((m + 1, 3), np.nan), rpy=np.full((m + 1, 3), np.nan),
        toes=np.full((m + 1, N_LEGS, 3), np.nan), regions=(), goal_toes=form.goal_toes)


def make_plan(form: Formulation, x: np.ndarray, choice: dict[tuple[int, int], int], *, status: str,
              reason: str, method: str, solver: str, gap: float, start: float,
              time_to_first: float = float("nan")) -> PosturePlan:
    """A found :class:`PosturePlan` from a solution vector and region choice {(round, leg): r}."""
    com, rpy, toes = form.postures(x)
    names = [form.start_regions] + [
        tuple(form.regions[choice[(j, i)]].name for i in range(N_LEGS)) for j in range(1, form.rounds + 1)]
    return PosturePlan(
        found=True, status=status, reason=reason, method=method, solver=solver, cost=form.cost_of(x),
        gap=gap, solve_time=time.perf_counter() - start, n_continuous=form.n, n_binary=form.n_binary,
        n_constraints=form.n_constraints, com=com, rpy=rpy, toes=toes, regions=tuple(names),
        goal_toes=form.goal_toes, time_to_first=time_to_first)


def region_choice_from_names(form: Formulation, assignment) -> dict[tuple[int, int], int]:
    """{(round, leg): region index} from M tuples of six region names; checks each name's wall."""
    if len(assignment) != form.rounds or any(len(row) != N_LEGS for row in assignment):
        raise InvalidInputError(f"assignment must be {form.rounds} rounds of 6 region names")
    index = {r.name: k for k, r in enumerate(form.regions)}
    choice = {}
    for j, row in enumerate(assignment, start=1):
        for leg, name in enumerate(row):
            if name not in index:
                raise InvalidInputError(f"assignment round {j}: unknown region {name!r}; the terrain "
                                        f"has {list(index)}")
            if form.regions[index[name]].wall != _wall_of(leg):
                raise InvalidInputError(f"assignment round {j}: leg {LEG_NAMES[leg]} must stay on the "
                                        f"{_wall_of(leg)} wall, got region {name!r}")
            choice[(j, leg)] = index[name]
    return choice


def _time_to_within(history: list[tuple[float, float]], cost: float, tol: float = 0.01) -> float:
    """First time in ``history`` [(t, cost)] at which the cost was within ``tol`` of ``cost``."""
    for t, value in history:
        if value <= cost + tol * abs(cost):
            return t
    return float("nan")


# --- SCIP (pyscipopt), the default ------------------------------------------------------------


def solve_scip(form: Formulation, rel_gap: float, time_limit: float, warm_start: PosturePlan | None,
               start: float) -> PosturePlan:
    """Solve the MICP with SCIP, the model built directly in pyscipopt (no modelling layer)."""
    try:
        from pyscipopt import SCIP_EVENTTYPE, Eventhdlr, Model, quicksum
    except ImportError as err:  # pragma: no cover - a dependency of the package
        raise SolverUnavailableError("pyscipopt is not installed: pip install pyscipopt") from err

    model = Model("posture")
    model.hideOutput()
    x = [model.addVar(f"x{k}", lb=form.lb[k], ub=form.ub[k]) for k in range(form.n)]
    _add_rows(model, quicksum, x, form.G, form.h)
    for s_index in range(len(form.socs)):
        rows = form.F[3 * s_index:3 * s_index + 3]
        residual = [quicksum(v * x[c] for c, v in zip(rows.indices[rows.indptr[a]:rows.indptr[a + 1]],
                                                      rows.data[rows.indptr[a]:rows.indptr[a + 1]]))
                    + form.g[3 * s_index + a] for a in range(3)]
        model.addCons(quicksum(r * r for r in residual) <= form.radius**2)
    binaries = {}
    for (j, leg), options in form.candidates.items():
        p = [x[k] for k in form.toe_index(j, leg)]
        for r in options:
            a, b = form.region_rows[r]
            if len(options) == 1:
                for row, rhs in zip(a, b):
                    model.addCons(quicksum(row[k] * p[k] for k in range(3)) <= rhs)
                continue
            binary = binaries[(j, leg, r)] = model.addVar(f"H{j}_{leg}_{r}", vtype="B")
            for row, rhs, big_m in zip(a, b, form.big_m[(j, leg, r)]):
                if big_m > 1e-12:
                    model.addCons(quicksum(row[k] * p[k] for k in range(3)) <= rhs + big_m * (1 - binary))
        if len(options) > 1:
            model.addCons(quicksum(binaries[(j, leg, r)] for r in options) == 1)
    for k, (j, leg, r) in enumerate(form.clearance_owner):
        lo, hi = form.C.indptr[k], form.C.indptr[k + 1]
        lhs = quicksum(v * x[c] for c, v in zip(form.C.indices[lo:hi], form.C.data[lo:hi]))
        relax = form.clearance_big_m[k] * (1 - binaries[(j, leg, r)]) if (j, leg, r) in binaries else 0.0
        model.addCons(lhs <= form.c_rhs[k] + relax)
    # one epigraph variable per squared term: SCIP's outer approximation of a sum of 1-D squares
    # converges in a few cuts, that of one 200-dimensional quadratic does not
    terms = []
    for k in range(form.S.shape[0]):
        lo, hi = form.S.indptr[k], form.S.indptr[k + 1]
        residual = quicksum(v * x[c] for c, v in zip(form.S.indices[lo:hi], form.S.data[lo:hi])) + form.e[k]
        term = model.addVar(f"t{k}", lb=0.0)
        model.addCons(form.w[k] * residual * residual <= term)
        terms.append(term)
    if form.is_mirror_symmetric():   # keeps one of each mirrored pair of plans (see the Formulation)
        model.addCons(quicksum(x[form.index(j, _RPY)[1]] for j in range(1, form.rounds + 1)) >= 0)
    model.setObjective(quicksum(terms), "minimize")
    epigraph = terms
    model.setParam("limits/gap", rel_gap)
    model.setParam("limits/time", max(time_limit - (time.perf_counter() - start), 0.01))

    history: list[tuple[float, float]] = []

    class _Incumbents(Eventhdlr):
        def eventinit(self):
            self.model.catchEvent(SCIP_EVENTTYPE.BESTSOLFOUND, self)

        def eventexit(self):
            self.model.dropEvent(SCIP_EVENTTYPE.BESTSOLFOUND, self)

        def eventexec(self, event):
            history.append((time.perf_counter() - start, self.model.getSolObjVal(self.model.getBestSol())))

    model.includeEventhdlr(_Incumbents(), "incumbents", "records when each incumbent was found")
    if warm_start is not None and warm_start.found and warm_start.rounds == form.rounds:
        _scip_warm_start(model, form, x, binaries, epigraph, warm_start)
    model.optimize()
    status = model.getStatus()
    if model.getNSols() == 0:
        if status == "infeasible":
            return not_found(form, "infeasible", _infeasible_reason(form), "micp", "scip", start)
        return not_found(form, "time_limit" if status == "timelimit" else "solver_error",
                         f"SCIP stopped with status {status!r} before finding a plan; raise time_limit",
                         "micp", "scip", start)
    best = model.getBestSol()
    values = np.array([model.getSolVal(best, v) for v in x])
    choice = {}
    for (j, leg), options in form.candidates.items():
        choice[(j, leg)] = options[0] if len(options) == 1 else max(
            options, key=lambda r: model.getSolVal(best, binaries[(j, leg, r)]))
    gap = float(model.getGap())
    proven = status in ("optimal", "gaplimit") and gap <= rel_gap + 1e-12
    cost = form.cost_of(values)
    return make_plan(form, values, choice, status="optimal" if proven else "feasible",
                     reason="" if proven else f"SCIP stopped ({status}) at relative gap {gap:.2e}",
                     method="micp", solver="scip", gap=gap, start=start,
                     time_to_first=_time_to_within(history, cost))


def _add_rows(model, quicksum, x, matrix: sp.csr_matrix, rhs: np.ndarray) -> None:
    for r in range(matrix.shape[0]):
        lo, hi = matrix.indptr[r], matrix.indptr[r + 1]
        model.addCons(quicksum(v * x[c] for c, v in zip(matrix.indices[lo:hi], matrix.data[lo:hi])) <= rhs[r])


def _scip_warm_start(model, form, x, binaries, epigraph, plan: PosturePlan) -> None:
    solution = model.createSol()
    values = np.concatenate([np.concatenate([plan.com[j], plan.rpy[j], plan.toes[j].ravel()])
                             for j in range(1, form.rounds + 1)])
    for var, value in zip(x, values):
        model.setSolVal(solution, var, value)
    index = {r.name: k for k, r in enumerate(form.regions)}
    for (j, leg, r), var in binaries.items():
        model.setSolVal(solution, var, 1.0 if index[plan.regions[j][leg]] == r else 0.0)
    for k, term in enumerate(epigraph):
        lo, hi = form.S.indptr[k], form.S.indptr[k + 1]
        residual = form.S.data[lo:hi] @ values[form.S.indices[lo:hi]] + form.e[k]
        model.setSolVal(solution, term, form.w[k] * residual**2)
    model.addSol(solution, free=True)


def _infeasible_reason(form: Formulation) -> str:
    return (f"no sequence of {form.rounds} postures keeps every toe on a contact region within the "
            "step bounds and the legs' workspaces (constraints A-D); the walls may be out of reach, "
            "or more rounds or larger step bounds are needed")


# --- Gurobi, only when asked for --------------------------------------------------------------


def solve_gurobi(form: Formulation, rel_gap: float, time_limit: float, warm_start: PosturePlan | None,
                 start: float) -> PosturePlan:
    """Solve the MICP with Gurobi; needs gurobipy and a full licence (the pip licence is too small)."""
    try:
        import gurobipy as gp
    except ImportError as err:
        raise SolverUnavailableError("solver='gurobi' needs gurobipy and a full Gurobi licence; "
                                     "use solver='scip' (default) or solver='bnb'") from err
    try:
        env = gp.Env(params={"OutputFlag": 0})
        model = gp.Model("posture", env=env)
        x = model.addMVar(form.n, lb=form.lb, ub=form.ub)
        model.addConstr(form.G @ x <= form.h)
        for s_index in range(len(form.socs)):
            residual = model.addMVar(3, lb=-gp.GRB.INFINITY)
            rows = slice(3 * s_index, 3 * s_index + 3)
            model.addConstr(residual == form.F[rows] @ x + form.g[rows])
            model.addConstr(residual @ residual <= form.radius**2)
        binaries = {}
        for (j, leg), options in form.candidates.items():
            p = x[form.toe_index(j, leg)]
            for r in options:
                a, b = form.region_rows[r]
                if len(options) == 1:
                    model.addConstr(a @ p <= b)
                    continue
                binaries[(j, leg, r)] = model.addVar(vtype=gp.GRB.BINARY)
                model.addConstr(a @ p <= b + form.big_m[(j, leg, r)] * (1 - binaries[(j, leg, r)]))
            if len(options) > 1:
                model.addConstr(gp.quicksum(binaries[(j, leg, r)] for r in options) == 1)
        for k, (j, leg, r) in enumerate(form.clearance_owner):
            relax = form.clearance_big_m[k] * (1 - binaries[(j, leg, r)]) if (j, leg, r) in binaries else 0.0
            model.addConstr(form.C[k] @ x <= form.c_rhs[k] + relax)
        model.setObjective(x @ form.P @ x + form.c @ x + form.const)
        model.Params.MIPGap = rel_gap
        model.Params.TimeLimit = max(time_limit - (time.perf_counter() - start), 0.01)
        model.optimize()
    except gp.GurobiError as err:
        raise SolverUnavailableError(f"Gurobi could not solve the posture MICP ({err}); a size-limited "
                                     "licence cannot hold it. Use solver='scip' or 'bnb'") from err
    if model.SolCount == 0:
        if model.Status == gp.GRB.INFEASIBLE:
            return not_found(form, "infeasible", _infeasible_reason(form), "micp", "gurobi", start)
        return not_found(form, "time_limit", f"Gurobi status {model.Status} without a plan", "micp",
                         "gurobi", start)
    values = np.asarray(x.X)
    choice = {}
    for (j, leg), options in form.candidates.items():
        choice[(j, leg)] = options[0] if len(options) == 1 else max(
            options, key=lambda r: binaries[(j, leg, r)].X)
    gap = float(model.MIPGap)
    proven = model.Status == gp.GRB.OPTIMAL
    return make_plan(form, values, choice, status="optimal" if proven else "feasible",
                     reason="" if proven else f"Gurobi stopped at gap {gap:.2e}", method="micp",
                     solver="gurobi", gap=gap, start=start)


# --- our own branch-and-bound over region assignments, Clarabel at each node -------------------


def _hull_2d(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def _hull_3d(points: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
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


def _region_hull(regions: list[ContactRegion]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The convex hull of the union of some regions of one wall as ``(C, d, E, f)``: C p <= d, E p = f.

    This is the tightest convex relaxation of "the toe lies in one of these regions" for one toe
    in one round (the projection of the disjunctive hull formulation).
    """
    if len(regions) == 1:
        a, b = _halfspaces(regions[0])
        n, d = regions[0].plane()
        return a, b, n[None], np.array([d])
    n, d = regions[0].plane()
    coplanar = all(np.allclose(r.normal, n) and abs(r.plane()[1] - d) < 1e-9 for r in regions)
    vertices = np.vstack([r.vertices for r in regions])
    if coplanar:
        u = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        a2, b2 = _hull_2d(vertices @ np.stack([u, w], axis=1))
        return a2[:, :1] * u + a2[:, 1:2] * w, b2, n[None], np.array([d])
    a, b = _hull_3d(vertices)
    return a, b, np.zeros((0, 3)), np.zeros(0)


class _NodeSolver:
    """Solves the convex relaxation of a node (each toe in the hull of its allowed regions).

    When every (round, toe) has the same number of plane equalities whatever subset of its
    candidates is allowed (all candidates coplanar, or a single one), each (round, toe) gets a
    fixed block of hull rows, padded with repeated rows, so every node has the same sparsity:
    one Clarabel solver is set up once and each node only updates A's values and b, which skips
    the set-up (~40 % of a node's time on the obstacle MICP), and the variables pinned by their
    bounds are eliminated (~12 %). Otherwise each node is set up anew.
    """

    def __init__(self, form: Formulation) -> None:
        import clarabel

        self.form = form
        n = form.n
        self.P = sp.triu(2.0 * form.P).tocsc()
        # Only round 1's bounds and the rotation limits: the other bounds are implied by the step
        # rows (start +- j step), the hull rows (the wall's extent) and the cones (the reach), and
        # every row less makes each interior-point solve cheaper.
        keep = np.concatenate([np.arange(ROUND_SIZE)]
                              + [form.index(j, _RPY) for j in range(2, form.rounds + 1)])
        eye = sp.identity(n, format="csr")[keep]
        steps = _needed_step_rows(form)
        rows, rhs = [eye, -eye, form.G[steps]], [form.ub[keep], -form.lb[keep], form.h[steps]]
        if form.is_mirror_symmetric():   # -sum_j pitch[j] <= 0, see Formulation.is_mirror_symmetric
            pitch = [form.index(j, _RPY)[1] for j in range(1, form.rounds + 1)]
            rows.append(sp.csr_matrix((-np.ones(len(pitch)), ([0] * len(pitch), pitch)), shape=(1, n)))
            rhs.append(np.zeros(1))
        # the clearance rows, relaxed by their big-M except where a node fixes the toe's region
        # (:meth:`_clearance_b`): same rows in every node, only their right-hand sides change
        self.clearance_start = sum(block.shape[0] for block in rows)
        rows.append(form.C)
        rhs.append(form.c_rhs + form.clearance_big_m)
        key_index = {key: k for k, key in enumerate(form.candidates)}
        self.clearance_key = np.array([key_index[(j, leg)] for j, leg, _ in form.clearance_owner], dtype=int)
        self.clearance_region = np.array([r for _, _, r in form.clearance_owner], dtype=int)
        fixed = sp.vstack(rows).tocoo()
        self.fixed = (fixed.row, fixed.col, fixed.data, np.concatenate(rhs))
        # SOC blocks (radius; F x + g): s = b - A x with A = [0; -F], b = [radius; g]
        f = form.F.tocoo()
        soc_rhs = np.zeros(4 * len(form.socs))
        soc_rhs[0::4] = form.radius
        soc_rhs[(np.arange(len(form.g)) // 3) * 4 + 1 + np.arange(len(form.g)) % 3] = form.g
        self.soc = ((f.row // 3) * 4 + 1 + f.row % 3, f.col, -f.data, soc_rhs)
        self.n_soc = len(form.socs)
        self.settings = clarabel_settings()
        self.solves = 0
        self.keys = list(form.candidates)
        self.blocks: dict[tuple, tuple] = {}   # (key, allowed) -> (eq rows (k,3), eq rhs, ineq, rhs)
        self.hulls: dict[frozenset, tuple] = {}
        subsets = {key: [frozenset(c) for size in range(1, len(options) + 1)
                         for c in itertools.combinations(options, size)]
                   for key, options in form.candidates.items()}
        for key, options in subsets.items():
            for allowed in options:
                self._block(key, allowed)
        n_eq = {key: {len(self.blocks[(key, a)][1]) for a in options} for key, options in subsets.items()}
        self.fixed_structure = all(len(counts) == 1 for counts in n_eq.values())
        self.ineq_size: dict | None = None
        if self.fixed_structure:
            self.eq_size = {key: counts.pop() for key, counts in n_eq.items()}
            self.ineq_size = {key: max(len(self.blocks[(key, a)][3]) for a in options)
                              for key, options in subsets.items()}
            root = {key: frozenset(options) for key, options in form.candidates.items()}
            a, b, _ = self._assemble(root)
            a, b = self._prepare_reduction(a, b)
            self._prepare_updates(a)
            self.settings.presolve_enable = False   # presolve would change the rows between nodes
            self.solver = clarabel.DefaultSolver(self.P_free, self.q_free, self.A, b, self.cones,
                                                 self.settings)
            if not self.solver.is_data_update_allowed():
                self.fixed_structure = False
            else:
                self._prepare_slices(root)

    def _clearance_b(self, allowed: dict) -> np.ndarray:
        """Right-hand sides of the clearance rows at a node: exact where the toe's region is fixed."""
        single = np.array([next(iter(allowed[key])) if len(allowed[key]) == 1 else -1 for key in self.keys])
        binding = single[self.clearance_key] == self.clearance_region
        return self.form.c_rhs + np.where(binding, 0.0, self.form.clearance_big_m)

    def _block(self, key: tuple[int, int], allowed: frozenset) -> tuple:
        if (key, allowed) not in self.blocks:
            if allowed not in self.hulls:
                self.hulls[allowed] = _region_hull([self.form.regions[r] for r in sorted(allowed)])
            c, d, e, f = self.hulls[allowed]
            self.blocks[(key, allowed)] = (e, f, c, d)
        return self.blocks[(key, allowed)]

    def _padded(self, key, allowed) -> tuple:
        e, f, c, d = self._block(key, allowed)
        pad = self.ineq_size[key] - len(d)
        if pad:
            c, d = np.vstack([c, np.repeat(c[-1:], pad, axis=0)]), np.concatenate([d, np.repeat(d[-1], pad)])
        return e, f, c, d

    def _assemble(self, allowed: dict) -> tuple:
        """(A as COO triplets, b, cones) of a node; rows: equalities, inequalities, cones."""
        import clarabel

        form = self.form
        padded = self.ineq_size is not None
        pieces = [self._padded(key, allowed[key]) if padded else self._block(key, allowed[key])
                  for key in self.keys]
        rows, cols, vals, rhs = [], [], [], []
        offset = 0

        def add(matrix, vector, idx):
            nonlocal offset
            k = len(vector)
            rows.append(np.repeat(np.arange(k), 3) + offset)
            cols.append(np.tile(idx, k))
            vals.append(matrix.ravel())
            rhs.append(vector)
            offset += k

        for key, (e, f, _, _) in zip(self.keys, pieces):
            add(e, f, form.toe_index(*key))
        n_eq = offset
        r, c, v, b = self.fixed
        rows.append(r + offset)
        cols.append(c)
        vals.append(v)
        rhs.append(b)
        offset += len(b)
        for key, (_, _, c_rows, d) in zip(self.keys, pieces):
            add(c_rows, d, form.toe_index(*key))
        n_ineq = offset - n_eq
        self._n_eq, self._n_ineq = n_eq, n_ineq
        r, c, v, b = self.soc
        rows.append(r + offset)
        cols.append(c)
        vals.append(v)
        rhs.append(b)
        coo = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))
        cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(n_ineq)] + [
            clarabel.SecondOrderConeT(4)] * self.n_soc
        b = np.concatenate(rhs)
        start = n_eq + self.clearance_start
        b[start:start + len(form.c_rhs)] = self._clearance_b(allowed)
        return coo, b, cones

    def _prepare_reduction(self, coo, b: np.ndarray) -> tuple[tuple, np.ndarray]:
        """Eliminate the variables whose bounds pin them (a toe's x on a flat wall: every candidate
        region of the toe lies on one plane x = const): fewer columns, and the rows left with no
        free entry (those planes, their bounds) dropped; each node then solves a smaller KKT system.
        """
        import clarabel

        form = self.form
        rows, cols, vals = coo
        fixed = form.ub - form.lb <= 1e-12
        self.free = np.flatnonzero(~fixed)
        self.pinned = np.flatnonzero(fixed)
        self.t = form.lb[self.pinned]
        value = np.zeros(form.n)
        value[self.pinned] = self.t
        column_map = np.full(form.n, -1)
        column_map[self.free] = np.arange(len(self.free))
        n_linear = self._n_eq + self._n_ineq
        has_free = np.bincount(rows[column_map[cols] >= 0], minlength=len(b)) > 0
        keep_row = has_free | (np.arange(len(b)) >= n_linear)        # cone rows always stay
        residual = b - np.bincount(rows, weights=vals * value[cols], minlength=len(b))
        dropped = ~keep_row
        eq = np.arange(len(b)) < self._n_eq
        # a dropped row is the same in every node: violated, no node is feasible
        self.infeasible = bool(np.any(np.abs(residual[dropped & eq]) > 1e-9)
                               or np.any(residual[dropped & ~eq] < -1e-9))
        row_map = np.cumsum(keep_row) - 1
        self.keep_rows = np.flatnonzero(keep_row)
        self.pinned_entries = np.flatnonzero(fixed[cols])
        self.pinned_weight = value[cols[self.pinned_entries]]
        self.pinned_rows = rows[self.pinned_entries]
        self.keep_entries = np.flatnonzero(~fixed[cols] & keep_row[rows])
        n_eq = int(np.count_nonzero(keep_row[:self._n_eq]))
        n_ineq = int(np.count_nonzero(keep_row[self._n_eq:n_linear]))
        self.cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(n_ineq)] + [
            clarabel.SecondOrderConeT(4)] * self.n_soc
        p_full = form.P.tocsr()
        p_free = p_full[self.free][:, self.free]
        self.P_free = sp.triu(2.0 * p_free).tocsc()
        self.q_free = form.c[self.free] + 2.0 * (p_full[self.free][:, self.pinned] @ self.t)
        p_pinned = p_full[self.pinned][:, self.pinned]
        self.const_free = form.const + float(self.t @ (p_pinned @ self.t) + form.c[self.pinned] @ self.t)
        self.n_rows = len(b)
        reduced = (row_map[rows[self.keep_entries]], column_map[cols[self.keep_entries]],
                   vals[self.keep_entries])
        return reduced, self._reduce_b(vals, b)

    def _reduce_b(self, vals: np.ndarray, b: np.ndarray) -> np.ndarray:
        shift = np.bincount(self.pinned_rows, weights=vals[self.pinned_entries] * self.pinned_weight,
                            minlength=self.n_rows)
        return (b - shift)[self.keep_rows]

    def _prepare_updates(self, coo) -> None:
        rows, cols, vals = coo
        marker = np.arange(1, len(vals) + 1, dtype=float)
        shape = (int(rows.max()) + 1, len(self.free))
        # keep explicit zeros: build the CSC from the markers, then map values through them
        self.A = sp.csc_matrix((marker, (rows, cols)), shape=shape)
        self.perm = self.A.data.astype(int) - 1
        self.A.data = vals[self.perm]

    def _prepare_slices(self, root: dict) -> None:
        """Where each (round, toe)'s hull values and right-hand sides sit in the COO values and b."""
        (_, _, vals), b, _ = self._assemble(root)
        self.base_vals, self.base_b = vals, b
        self.val_slices, self.b_slices = {}, {}
        eq_offset, eq_rows = 0, sum(self.eq_size.values())
        ineq_offset = eq_rows + len(self.fixed[3])
        val_eq, val_ineq = 0, 3 * eq_rows + len(self.fixed[2])
        for key in self.keys:
            k = self.eq_size[key]
            self.val_slices[key] = [slice(val_eq, val_eq + 3 * k)]
            self.b_slices[key] = [slice(eq_offset, eq_offset + k)]
            val_eq, eq_offset = val_eq + 3 * k, eq_offset + k
        for key in self.keys:
            k = self.ineq_size[key]
            self.val_slices[key].append(slice(val_ineq, val_ineq + 3 * k))
            self.b_slices[key].append(slice(ineq_offset, ineq_offset + k))
            val_ineq, ineq_offset = val_ineq + 3 * k, ineq_offset + k
        self.flat: dict[tuple, tuple] = {}

    def _update_data(self, allowed: dict) -> tuple[np.ndarray, np.ndarray]:
        vals, b = self.base_vals.copy(), self.base_b.copy()
        for key in self.keys:
            cache_key = (key, allowed[key])
            if cache_key not in self.flat:
                e, f, c, d = self._padded(key, allowed[key])
                self.flat[cache_key] = (e.ravel(), f, c.ravel(), d)
            e, f, c, d = self.flat[cache_key]
            (ve, vi), (be, bi) = self.val_slices[key], self.b_slices[key]
            vals[ve], vals[vi], b[be], b[bi] = e, c, f, d
        start = sum(self.eq_size.values()) + self.clearance_start
        b[start:start + len(self.form.c_rhs)] = self._clearance_b(allowed)
        return vals[self.keep_entries][self.perm], self._reduce_b(vals, b)

    def solve(self, allowed: dict[tuple[int, int], frozenset]) -> tuple[float, np.ndarray] | None:
        """(bound, x) of the node's relaxation, or None when it is infeasible."""
        import clarabel

        form = self.form
        if self.fixed_structure:
            if self.infeasible:
                return None
            vals, b = self._update_data(allowed)
            self.solver.update(A=vals, b=b)
            solution = self.solver.solve()
            self.solves += 1
            if str(solution.status) not in ("Solved", "AlmostSolved"):
                return None
            x = np.empty(form.n)
            x[self.free], x[self.pinned] = np.asarray(solution.x), self.t
            return float(solution.obj_val) + self.const_free, x
        else:
            (rows, cols, vals), b, cones = self._assemble(allowed)
            a = sp.csc_matrix((vals, (rows, cols)), shape=(len(b), form.n))
            solution = clarabel.DefaultSolver(self.P, form.c, a, b, cones, self.settings).solve()
        self.solves += 1
        if str(solution.status) not in ("Solved", "AlmostSolved"):
            return None
        return float(solution.obj_val) + form.const, np.asarray(solution.x)


def _needed_step_rows(form: Formulation) -> np.ndarray:
    """Rows of ``form.G`` that can bind: a toe coordinate fixed by the one plane of all its
    candidate regions in both rounds (a vertical wall's x, say) cannot step."""
    fixed = {}
    for (j, leg), options in form.candidates.items():
        planes = {(tuple(np.round(form.regions[r].normal, 12)), round(form.regions[r].plane()[1], 12))
                  for r in options}
        if len(planes) == 1:
            (normal, d), = planes
            axis = np.flatnonzero(np.abs(np.array(normal)) > 1 - 1e-12)
            if axis.size == 1:
                fixed[(j, leg)] = (int(axis[0]), d)
    keep = []
    row = 0
    for j in range(2, form.rounds + 1):
        for k in range(ROUND_SIZE):
            leg, axis = (k - 6) // 3, (k - 6) % 3
            same = (k >= 6 and (j, leg) in fixed and fixed[(j, leg)] == fixed.get((j - 1, leg))
                    and fixed[(j, leg)][0] == axis)
            if not same:
                keep += [row, row + 1]
            row += 2
    return np.array(keep, dtype=int)


def clarabel_settings():
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_rel = 1e-8
    settings.tol_gap_abs = 1e-8
    settings.tol_feas = 1e-8
    # measured on the obstacle MICP's nodes: without these two a node takes ~8 ms instead of ~6 ms
    settings.equilibrate_enable = False
    settings.iterative_refinement_enable = False
    return settings


def _propagate(form: Formulation, allowed: dict, boxes: dict, j: int, leg: int) -> bool:
    """Remove regions other rounds of ``leg`` cannot reach from round ``j``'s single region; False when
    some (round, leg) is left without a region."""
    (r,) = allowed[(j, leg)]
    low, high = boxes[r]
    for other in range(1, form.rounds + 1):
        if other == j or len(allowed[(other, leg)]) == 1 and other != j:
            continue
        reach = abs(other - j) * form.steps.toe
        keep = frozenset(q for q in allowed[(other, leg)]
                         if np.all(boxes[q][0] <= high + reach + 1e-12)
                         and np.all(boxes[q][1] >= low - reach - 1e-12))
        if not keep:
            return False
        allowed[(other, leg)] = keep
    return True


def solve_bnb(form: Formulation, rel_gap: float, time_limit: float, start: float) -> PosturePlan:
    """Branch-and-bound over the region of each toe in each round, each node solved by Clarabel.

    A node allows each (round, toe) a subset of its candidate regions; its relaxation puts the toe
    in the convex hull of that subset (:func:`_region_hull`, exact when the subset is one region),
    a convex QP with cones. Nodes are taken best bound first; a node's children inherit its bound
    and are only solved when taken (lazily), so children pruned by a better plan cost nothing.
    Branching splits the (round, toe) whose relaxed toe is farthest from every allowed region into
    single regions; fixing a region removes, in the toe's other rounds, the regions it cannot reach
    within the step bounds; a subproblem reached again by fixing in another order is skipped. A
    plan is found when a node's relaxed toes all lie in allowed regions (its relaxation is then
    exact). Proven: the search stops when the best open bound is within ``rel_gap`` of the plan.

    What it costs on the obstacle scenario, 8 rounds (96 binaries): 42 node solves of ~5 ms each.
    Because the search is best-first, the first plan within 1 % comes near the end of the search
    (a rounding or diving heuristic found only plans 45 % worse, at the price of extra solves).
    """
    import heapq

    solver = _NodeSolver(form)
    boxes = {r: (reg.vertices.min(axis=0), reg.vertices.max(axis=0)) for r, reg in enumerate(form.regions)}
    root = {key: frozenset(options) for key, options in form.candidates.items()}
    for (j, leg), options in list(root.items()):
        if len(options) == 1 and not _propagate(form, root, boxes, j, leg):
            return not_found(form, "infeasible", _infeasible_reason(form), "micp", "bnb", start)
    best: list = [np.inf, None, None]   # cost, x, choice
    history: list[tuple[float, float]] = []

    keys = list(form.candidates)
    toe_columns = np.array([form.toe_index(*key) for key in keys])          # (K, 3)
    region_a = [form.region_rows[r][0] for r in range(len(form.regions))]
    region_b = [form.region_rows[r][1] for r in range(len(form.regions))]

    def distances(x: np.ndarray) -> np.ndarray:
        """Largest row violation of every toe for every region, its clearance rows included, (K, R) [m]."""
        toes = x[toe_columns]
        table = np.stack([np.maximum((toes @ a.T - b).max(axis=1), 0.0)
                          for a, b in zip(region_a, region_b)], axis=1)
        if len(form.c_rhs):
            np.maximum.at(table, (solver.clearance_key, solver.clearance_region), form.C @ x - form.c_rhs)
        return table

    def branch_key(x: np.ndarray, allowed: dict):
        """The (round, toe) whose relaxed toe is farthest from all its allowed regions, or None."""
        table = distances(x)
        worst, worst_distance = None, 1e-6
        for k, key in enumerate(keys):
            regions = allowed[key]
            if len(regions) == 1:
                continue
            distance = min(table[k, r] for r in regions)
            if distance > worst_distance:
                worst, worst_distance = key, distance
        return worst

    def record(cost: float, x: np.ndarray, allowed: dict) -> None:
        if cost < best[0]:
            table = distances(x)
            chosen = {key: min(sorted(allowed[key]), key=lambda r: table[k, r]) for k, key in enumerate(keys)}
            best[:] = [cost, x, chosen]
            history.append((time.perf_counter() - start, cost))

    counter = 0
    seen = {frozenset(root.items())}
    queue = [(-np.inf, counter, root, None)]
    lower_bound = -np.inf
    status = "optimal"
    pruned_by_bound = False
    while queue:
        if time.perf_counter() - start > time_limit:
            status = "time_limit"
            break
        bound, _, allowed, x = heapq.heappop(queue)
        lower_bound = bound
        if bound >= best[0] - rel_gap * abs(best[0]):   # every node left is as bad: proven
            lower_bound = min(bound, best[0])
            pruned_by_bound = True
            break
        if x is None:   # lazily solve the node when it is first taken
            result = solver.solve(allowed)
            if result is None:
                continue
            node_bound, x = result
            counter += 1
            heapq.heappush(queue, (max(node_bound, bound), counter, allowed, x))
            continue
        worst = branch_key(x, allowed)
        if worst is None:   # every relaxed toe lies in an allowed region: the relaxation is a plan
            record(bound, x, allowed)
            continue
        for r in sorted(allowed[worst]):
            child = dict(allowed)
            child[worst] = frozenset([r])
            if not _propagate(form, child, boxes, *worst):
                continue
            signature = frozenset(child.items())
            if signature in seen:   # the same subproblem, reached by fixing in another order
                continue
            seen.add(signature)
            counter += 1
            heapq.heappush(queue, (bound, counter, child, None))
    if best[1] is None:
        if status == "time_limit":
            return not_found(form, "time_limit", "the branch-and-bound found no plan within time_limit",
                             "micp", "bnb", start)
        return not_found(form, "infeasible", _infeasible_reason(form), "micp", "bnb", start)
    if status == "optimal" and not pruned_by_bound:   # every node explored
        lower_bound = best[0]
    gap = max(best[0] - lower_bound, 0.0) / max(abs(best[0]), 1e-12)
    proven = status == "optimal" and gap <= rel_gap + 1e-12
    return make_plan(form, best[1], best[2], status="optimal" if proven else "feasible",
                     reason="" if proven else f"stopped ({status}) at relative gap {gap:.2e}",
                     method="micp", solver="bnb", gap=gap, start=start,
                     time_to_first=_time_to_within(history, best[0]))
