"""The contact-force planner of section IV-B: one SOCP per instant.

The paper's problem, in force space (the gauge-free form, docs/ARCHITECTURE.md, Choices the paper
leaves open)::

    minimize    S_tau_inv - w sum_i n_i^T f_i  (+ tie-break  rho/2 sum_i ||f_i / mg||^2)
    subject to  sum_i G_i f_i = -[F_tot; M_tot]              equilibrium (eq. 3, 6; constraints G, H)
                |J_i^T f_i| <= S_tau_inv tau_max,  0 <= S_tau_inv <= 1              (I, eq. 8)
                n_i^T f_i >= f_min                                                    (J)
                ||f_i - (n_i^T f_i) n_i|| <= (mu / S_mu) n_i^T f_i                  (K, eq. 7)
                n_i^T f_i <= f_n_max,  |t_ij^T f_i| <= f_t_max       (optional, default off)

Tuning the weight: ``w = normal_weight / (m g)``, so ``normal_weight`` says how much S_tau_inv one
robot weight of extra total normal force is worth. With w = 0.01 N^-1 unscaled the normal term
(2-9) swamps S_tau_inv and it saturates at 1 (every motor at its limit); with the scaled weight
the optimum trades the two. Raise ``normal_weight`` to push harder into the walls (more friction
margin, measured S_mu above its floor, lower S_tau); lower it to spare the motors (S_tau up,
normal forces down to the least the shrunk cone allows). ``bench/force_planner.py --sweep``
prints S_tau and the total normal force against normal_weight on the nominal stance.

The linear objective alone has many optima (tangential forces are free along a face of the
set); the tiny tie-break ``regularization`` term picks the least-force one so that the forces are
unique and continuous from one instant to the next. Set it to 0 for the paper's problem as is.

The optional bounds ``max_normal_force`` and ``max_tangent_force`` (a box in each contact frame)
are not the paper's: they keep the forces inside what a command interface can express. The
optimum often pushes a toe far into its wall (up to ≈ 260 N where the legs' torque costs little),
and a command that clips such a set afterwards is no longer in equilibrium: on angled walls the
normals' sideways components no longer cancel the friction that holds them (TwoWallClimb-v0's
expert, whose action saturates at 160 N).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from planner.conic import ClarabelProblem, Solution
from planner.errors import InvalidInputError
from planner.force.rows import ContactRows, ForceBox, StanceMatrices
from planner.legs import LEG_NAMES, N_LEGS
from planner.model.robot import Hexapod
from planner.model.safety import factors_of
from planner.model.stance import Stance
from planner.model.stiffness import joint_targets, servo_offsets, wall_deflections
from planner.status import Status

DEFAULT_S_MU = 1.8
"""The paper's friction safety factor, found by hardware trials."""


@dataclass(frozen=True)
class ForceSettings:
    """What the force planner solves for: the settings stored with every plan it makes.

    Attributes:
        s_mu: friction safety factor S_mu the cone is shrunk by (>= 1; paper 1.8).
        normal_weight: w times m g, the worth of one robot weight of normal force (module doc).
        min_s_tau: least torque safety factor, the bound ``S_tau_inv <= 1 / min_s_tau`` (paper: 1).
        regularization: tie-break weight rho on sum ||f / mg||^2 (0 for the paper's problem).
        min_normal_force: f_min, least normal force at a stance toe [N] (paper: 0).
        max_normal_force: largest normal force at a stance toe [N] (paper: none, ``inf``).
        max_tangent_force: largest magnitude of each tangential component (t1, t2) of a stance
            toe's force [N] (paper: none, ``inf``).
        preferred_normal_force: a band (low, high) [N] for every stance toe's normal force, kept
            wherever forces within it meet every other constraint; elsewhere the problem above as
            set (None: that problem only, the paper's). Not the paper's: its optimum leaves some
            stance toes at 0-5 N, which realised slide with a tangential force of the same size
            (docs/ARCHITECTURE.md, Executed safety). :meth:`preferred` is the band's problem.
    """

    s_mu: float = DEFAULT_S_MU
    normal_weight: float = 0.1
    min_s_tau: float = 1.0
    regularization: float = 1e-3
    min_normal_force: float = 0.0
    max_normal_force: float = math.inf
    max_tangent_force: float = math.inf
    preferred_normal_force: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name, low in (("s_mu", 1.0), ("min_s_tau", 1.0), ("normal_weight", 0.0),
                          ("regularization", 0.0), ("min_normal_force", 0.0)):
            value = getattr(self, name)
            if not np.isfinite(value) or value < low:
                raise InvalidInputError(f"ForceSettings.{name} must be a number >= {low}, got {value}")
        for name in ("max_normal_force", "max_tangent_force"):
            value = getattr(self, name)
            if math.isnan(value) or value <= 0:
                raise InvalidInputError(f"ForceSettings.{name} must be a positive number of newtons (or inf "
                                        f"for no bound), got {value}")
        if self.max_normal_force < self.min_normal_force:
            raise InvalidInputError(f"ForceSettings.max_normal_force ({self.max_normal_force} N) is below "
                                    f"min_normal_force ({self.min_normal_force} N); no force meets both")
        for f in dataclasses.fields(self):
            if f.name != "preferred_normal_force":
                object.__setattr__(self, f.name, float(getattr(self, f.name)))
        if self.preferred_normal_force is not None:
            band = tuple(float(v) for v in np.asarray(self.preferred_normal_force, dtype=float).ravel())
            if len(band) != 2 or not (np.isfinite(band[0]) and 0.0 <= band[0] <= band[1] and band[1] > 0):
                raise InvalidInputError("ForceSettings.preferred_normal_force must be a band (low, high) "
                                        "with 0 <= low <= high and high > 0 [N], or None; got "
                                        f"{self.preferred_normal_force}")
            object.__setattr__(self, "preferred_normal_force", band)

    def preferred(self) -> ForceSettings | None:
        """The problem within :attr:`preferred_normal_force`: its band intersected with the
        normal-force bounds (and never below ``min_normal_force``), or None without a band."""
        if self.preferred_normal_force is None:
            return None
        low = max(self.preferred_normal_force[0], self.min_normal_force)
        high = max(low, min(self.preferred_normal_force[1], self.max_normal_force))
        return dataclasses.replace(self, min_normal_force=low, max_normal_force=high,
                                   preferred_normal_force=None)

    @property
    def box(self) -> ForceBox:
        """The optional bounds as the rows' :class:`~planner.force.rows.ForceBox`."""
        return ForceBox(self.max_normal_force, self.max_tangent_force)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ForceSettings:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise InvalidInputError(f"ForceSettings: unknown keys {sorted(unknown)}; valid: {sorted(names)}")
        return cls(**data)


@dataclass(frozen=True, eq=False)
class ForceResult:
    """The force planner's answer for one instant.

    Attributes:
        found: whether forces meeting every constraint were found.
        status: ``Status.OPTIMAL``, ``Status.INFEASIBLE`` or ``Status.SOLVER_ERROR``.
        solver_status: Clarabel's own status string.
        reason: why not, when not found (empty otherwise).
        forces: force the wall exerts on each toe, world frame, (6, 3) [N]; zero for a lifted leg.
        forces_local: the same in each toe's contact frame (normal, tangent 1, tangent 2), (6, 3) [N].
        torques: joint torques tau_i = J_i^T f_i, (6, 3) [N m].
        delta_wall: wall deflections that realise the forces, delta_com = 0, (6, 3) [m].
        joint_targets: servo set-points realising the forces, (6, 3) [rad] (a lifted leg keeps q).
        s_tau: torque safety factor tau_max / tau_c of the forces.
        s_mu: friction safety factor mu / mu_c of the forces (>= the planner's S_mu when found).
        mu_c: critical friction coefficient of the forces.
        tau_c: critical torque of the forces [N m].
        mu_c_per_leg: ||f_t|| / f_n per leg, (6,), 0 for a lifted leg.
        tau_c_per_leg: largest |tau| of each leg's joints, (6,) [N m], 0 for a lifted leg.
        objective: S_tau_inv - w sum n^T f (+ tie-break) at the optimum.
        solve_time: wall time including data set-up [s].
        iterations: interior-point iterations.
        n_variables, n_constraints: size of the SOCP solved (columns, rows of the built problem).
    """

    found: bool
    status: Status
    solver_status: str
    reason: str
    forces: np.ndarray
    forces_local: np.ndarray
    torques: np.ndarray
    delta_wall: np.ndarray
    joint_targets: np.ndarray
    s_tau: float
    s_mu: float
    mu_c: float
    tau_c: float
    mu_c_per_leg: np.ndarray
    tau_c_per_leg: np.ndarray
    objective: float
    solve_time: float
    iterations: int
    n_variables: int
    n_constraints: int


class ForcePlanner:
    """Plans contact forces for one instant; built once, re-solved with each new stance.

    Args:
        hexapod: the robot (default parameters when None).
        settings: what to solve for (:class:`ForceSettings`; its defaults are the paper's problem
            with a tiny tie-break). With a ``preferred_normal_force`` band, :meth:`solve` solves the
            band's problem first and the settings' own only where that one has no solution.
    """

    def __init__(self, hexapod: Hexapod | None = None, settings: ForceSettings | None = None) -> None:
        if settings is not None and not isinstance(settings, ForceSettings):
            raise InvalidInputError(f"settings must be a ForceSettings, got {type(settings).__name__}")
        self.hexapod = hexapod if hexapod is not None else Hexapod()
        self.settings = settings if settings is not None else ForceSettings()
        self._box = self.settings.box
        self._problems: dict[tuple[bool, ...], tuple[ContactRows, ClarabelProblem]] = {}
        preferred = self.settings.preferred()
        self._preferred = ForcePlanner(self.hexapod, preferred) if preferred is not None else None

    @property
    def n_problems(self) -> int:
        """How many SOCPs have been built: one per stance mask seen (and band), each re-solved since."""
        return len(self._problems) + (self._preferred.n_problems if self._preferred is not None else 0)

    @property
    def weight(self) -> float:
        """The paper's w [1/N]."""
        return self.settings.normal_weight / self.hexapod.params.weight

    def _problem(self, stance: Stance) -> tuple[ContactRows, ClarabelProblem]:
        key = tuple(stance.in_stance)
        cached = self._problems.get(key)
        if cached is None:
            n = len(stance.legs)
            columns, _, _ = self._box.rows(n)
            # S_tau_inv; S_tau_inv <= bound; then the optional force bounds.
            rows = ContactRows(n, extra_cols=1, extra_rows=1 + len(columns))
            pattern = rows.pattern()
            pattern[rows.torques, -1] = True
            pattern[rows.extra[0], -1] = True
            pattern[rows.extra[1:], columns] = True
            scale = self.settings.regularization / self.hexapod.params.weight**2
            p_diagonal = np.concatenate([np.full(3 * n, scale), [0.0]])
            cached = rows, ClarabelProblem(pattern, rows.cones(), p_diagonal)
            self._problems[key] = cached
        return cached

    def _data(self, rows: ContactRows, mats: StanceMatrices) -> tuple[np.ndarray, ...]:
        settings = self.settings
        a, b = rows.fill(mats, mats.friction / settings.s_mu, 0.0, settings.min_normal_force)
        a[rows.torques, -1] = -self.hexapod.params.tau_max  # |tau| <= S_tau_inv tau_max
        a[rows.extra[0], -1] = 1.0
        b[rows.extra[0]] = 1.0 / settings.min_s_tau
        columns, signs, bounds = self._box.rows(rows.n)
        a[rows.extra[1:], columns] = signs
        b[rows.extra[1:]] = bounds
        q = np.zeros(rows.nx)
        q[0:3 * rows.n:3] = -self.weight
        q[-1] = 1.0
        return a, b, q

    def solve(self, stance: Stance) -> ForceResult:
        """Plan the contact forces for ``stance``; infeasibility is a result, not an exception."""
        if not isinstance(stance, Stance):
            raise InvalidInputError(f"solve() takes a planner.Stance, got {type(stance).__name__}")
        if self._preferred is not None:
            within = self._preferred.solve(stance)
            if within.found:
                return within
            result = self._solve(stance)
            return dataclasses.replace(result, solve_time=result.solve_time + within.solve_time)
        return self._solve(stance)

    def _solve(self, stance: Stance) -> ForceResult:
        mats = StanceMatrices.of(self.hexapod, stance)
        rows, problem = self._problem(stance)
        a, b, q = self._data(rows, mats)
        solution = problem.solve(a, b, q)
        if solution.solved:
            return self._found(stance, mats, solution, problem)
        relaxed = b.copy()
        relaxed[rows.extra[0]] = 1e3  # let S_tau_inv exceed its bound: is it torque or friction?
        probe = problem.solve(a, relaxed, q)
        reason = self._reason(mats, solution, probe)
        zeros = np.zeros((N_LEGS, 3))
        return ForceResult(False, solution.status, solution.solver_status, reason, zeros, zeros, zeros, zeros,
                           stance.joint_angles.copy(), 0.0, 0.0, np.nan, np.nan, np.zeros(N_LEGS),
                           np.zeros(N_LEGS), np.nan, solution.solve_time + probe.solve_time,
                           solution.iterations, problem.n_variables, problem.n_constraints)

    def _reason(self, mats: StanceMatrices, failed: Solution, probe: Solution) -> str:
        settings = self.settings
        if failed.status is not Status.INFEASIBLE:
            return f"the solver stopped with status {failed.solver_status}"
        tau_max = self.hexapod.params.tau_max
        cone = ", ".join(f"{m / settings.s_mu:.3f}" for m in np.unique(mats.friction))
        if probe.solved:
            s_tau = 1 / probe.x[-1]
            return (f"torque: balancing the load inside the friction cone mu/S_mu = {cone} needs joint "
                    f"torques up to {probe.x[-1] * tau_max:.1f} N m, S_tau = {s_tau:.2f} < "
                    f"{settings.min_s_tau} (tau_max = {tau_max} N m); change the posture or lower S_mu")
        legs = ", ".join(LEG_NAMES[i] for i in mats.legs)
        bounds, widen = "", ""
        if math.isfinite(settings.max_normal_force) or math.isfinite(settings.max_tangent_force):
            bounds = (f" and the force bounds (f_n <= {settings.max_normal_force:g} N, |f_t| <= "
                      f"{settings.max_tangent_force:g} N per tangent)")
            widen = ", widen the force bounds"
        return (f"friction: no forces on the stance legs ({legs}) balance the load inside the friction "
                f"cone mu/S_mu = {cone}{bounds} at any torque; raise mu, lower S_mu ({settings.s_mu})"
                f"{widen} or change the posture")

    def _found(self, stance: Stance, mats: StanceMatrices, solution: Solution,
               problem: ClarabelProblem) -> ForceResult:
        legs, n = mats.legs, len(mats.legs)
        local = solution.x[:3 * n].reshape(n, 3)
        torques = mats.torques(local)
        factors = factors_of(legs, local, torques, mats.friction, self.hexapod.params.tau_max)
        forces = mats.to_world(local)
        forces_local = np.zeros((N_LEGS, 3))
        forces_local[legs] = local
        gains = self.hexapod.params.joint_stiffness
        delta_wall = np.zeros((N_LEGS, 3))
        delta_wall[legs] = wall_deflections(mats.jacobians, servo_offsets(torques, gains))
        targets = stance.joint_angles.copy()
        targets[legs] = joint_targets(targets[legs], torques, gains)
        return ForceResult(True, solution.status, solution.solver_status, "", forces, forces_local,
                           factors.torques, delta_wall, targets, factors.s_tau, factors.s_mu, factors.mu_c,
                           factors.tau_c, factors.mu_c_per_leg, factors.tau_c_per_leg, solution.objective,
                           solution.solve_time, solution.iterations, problem.n_variables,
                           problem.n_constraints)
