"""Safety projection: the nearest safe contact forces to proposed ones (the safety filter's core).

Given proposed forces, find in least squares the nearest forces that balance the load, lie in the
friction cone shrunk by ``s_mu``, keep every joint torque within ``tau_max / s_tau`` and push each
stance toe with at least ``min_normal_force``::

    minimize    sum_i ||f_i - f_i^prop||^2
    subject to  sum_i G_i f_i = -[F_tot; M_tot]
                |J_i^T f_i| <= tau_max / s_tau,   n_i^T f_i >= f_min
                ||f_i - (n_i^T f_i) n_i|| <= (mu / s_mu) n_i^T f_i

Optionally the forces also stay within ``max_change`` [N] of a ``reference`` (the forces the toes
exert now), componentwise in each contact frame: a rate bound, so that the forces asked for can
be realised within one control step. When the bound and the safe set do not meet, the bound is
dropped (``rate_bound_met=False``): safety comes first.

Optionally, too, a margin for what the robot realises: every force within ``realisation_error``
[N] of a stance toe's commanded force keeps the cone shrunk by ``realised_s_mu``, i.e.

    ||f_t|| <= (mu / realised_s_mu) f_n - realisation_error sqrt(1 + (mu / realised_s_mu)^2)

(the ball of that radius around f inside that cone: a second cone, offset). The commanded force
then holds ``realised_s_mu`` however the execution misses it within the radius. Where that and
the rest of the safe set do not meet, the margin is dropped (``realisation_bound_met=False``),
after the rate bound.

When that set is empty, the forces with the most margin are returned instead: the ones that
violate the cone, torque and normal-force bounds by the least common amount ``sigma`` (with a
small pull toward the proposal), marked ``feasible=False`` with the violation and the reason.
Forces are scaled by the robot's weight inside the solver so its tolerances mean the same for
any robot.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from planner.conic import ClarabelProblem, Solution
from planner.errors import InvalidInputError, SolverUnavailableError
from planner.force.planner import DEFAULT_S_MU
from planner.force.rows import ContactRows, ForceBox, StanceMatrices
from planner.generated import GeneratedProblem
from planner.model.robot import Hexapod, HexapodParams
from planner.model.safety import check_forces, factors_of
from planner.model.stance import Stance
from planner.status import Status

DEFAULT_MIN_NORMAL_FORCE = 2.0
"""Least normal force at a stance toe in the projection [N]: a toe barely touching holds nothing."""
_PULL = 1e-3
"""Weight of the pull toward the proposal when minimising the violation (in robot weights^2)."""


@dataclass(frozen=True, eq=False)
class ProjectionResult:
    """The projected forces and what it took.

    Attributes:
        feasible: whether safe forces exist (then ``forces`` is the projection).
        status: ``Status.OPTIMAL`` (the projection, or the most-margin forces when infeasible) or
            ``Status.SOLVER_ERROR``.
        solver_status: Clarabel's own status string (``"Solved"`` also for the shortcut).
        reason: why no safe forces exist (empty when feasible).
        forces: safe forces (or those with the most margin), world frame, (6, 3) [N].
        correction: ||forces - proposed|| over the stance legs (Frobenius) [N].
        violation: by how much the best forces break the bounds when infeasible, else 0 [N].
        s_mu: friction safety factor of ``forces``.
        s_tau: torque safety factor of ``forces``.
        solve_time: wall time including data set-up [s].
        iterations: interior-point iterations (0 when the equilibrium projection was already safe).
        rate_bound_met: whether ``forces`` are within the rate bound of the reference (True when
            none was asked for).
        realisation_bound_met: whether ``forces`` keep the realisation margin (True when none was
            asked for).
    """

    feasible: bool
    status: Status
    solver_status: str
    reason: str
    forces: np.ndarray
    correction: float
    violation: float
    s_mu: float
    s_tau: float
    solve_time: float
    iterations: int
    rate_bound_met: bool = True
    realisation_bound_met: bool = True


PROJECTION_SOLVERS = ("clarabel", "generated")
"""How :class:`ForceProjector` solves a projection: ``"clarabel"``, by Clarabel; ``"generated"``,
by a QOCO solver generated for its sparsity pattern (:mod:`planner.generated`), and by Clarabel
where that one does not solve it (QOCO detects no infeasibility: Clarabel says why)."""


@dataclass(frozen=True, eq=False)
class _Problems:
    """A projection's problem for one stance mask: Clarabel's, and with the ``"generated"`` solver
    the generated one, tried first."""

    rows: ContactRows
    clarabel: ClarabelProblem
    generated: GeneratedProblem | None = None

    def solve(self, a: np.ndarray, b: np.ndarray, q: np.ndarray) -> Solution:
        if self.generated is None:
            return self.clarabel.solve(a, b, q)
        first = self.generated.solve(a, b, q)
        if first.solved:
            return first
        second = self.clarabel.solve(a, b, q)
        return dataclasses.replace(second, solve_time=second.solve_time + first.solve_time)


class ForceProjector:
    """Projects proposed forces onto the safe set; one problem per stance mask, reused.

    Args:
        hexapod: the robot (default: the paper's).
        solver: one of :data:`PROJECTION_SOLVERS`; ``"generated"`` falls back to ``"clarabel"`` with a warning
            where the generated solver cannot be built (no qocogen, no C compiler).
    """

    def __init__(self, hexapod: Hexapod | None = None, solver: str = "clarabel") -> None:
        if solver not in PROJECTION_SOLVERS:
            raise InvalidInputError(f"solver must be one of {PROJECTION_SOLVERS}, got {solver!r}")
        self.hexapod = hexapod if hexapod is not None else Hexapod()
        self.solver = solver
        self._projections: dict[tuple, _Problems] = {}  # by (mask, box, rate bound, realisation)
        self._fallbacks: dict[tuple, tuple[ContactRows, ClarabelProblem]] = {}

    def _projection(self, stance: Stance, box: ForceBox, rate_bound: bool, realisation: bool) -> _Problems:
        key = (stance.in_stance.tobytes(), box, rate_bound, realisation)
        if key not in self._projections:
            rows, pattern = _layout(len(stance.legs), box, rate_bound, realisation)
            p_diagonal = np.full(rows.nx, 2.0)
            problems = _Problems(rows, ClarabelProblem(pattern, rows.cones(), p_diagonal))
            if self.solver == "generated":
                try:
                    generated = _generated(rows, pattern)
                except SolverUnavailableError as error:
                    warnings.warn(f"the safety projection solves with Clarabel: {error}", stacklevel=3)
                    self.solver = "clarabel"
                else:
                    problems = dataclasses.replace(problems, generated=generated)
            self._projections[key] = problems
        return self._projections[key]

    def _fallback(self, stance: Stance, box: ForceBox) -> tuple[ContactRows, ClarabelProblem]:
        key = (tuple(stance.in_stance), box)
        if key not in self._fallbacks:
            columns, _, _ = box.rows(len(stance.legs))
            # sigma; sigma >= 0, then the force box relaxed by sigma like every other bound
            rows = ContactRows(len(stance.legs), extra_cols=1, extra_rows=1 + len(columns))
            pattern = rows.pattern()
            pattern[rows.torques, -1] = True
            pattern[rows.normal, -1] = True
            pattern[rows.extra, -1] = True
            pattern[rows.extra[1:], columns] = True
            pattern[rows.cone[0::3], -1] = True
            p_diagonal = np.concatenate([np.full(3 * rows.n, 2 * _PULL), [0.0]])
            self._fallbacks[key] = rows, ClarabelProblem(pattern, rows.cones(), p_diagonal)
        return self._fallbacks[key]

    def project(self, stance: Stance, proposed, s_mu: float = DEFAULT_S_MU, s_tau: float = 1.0,
                min_normal_force: float = DEFAULT_MIN_NORMAL_FORCE, max_normal_force: float = math.inf,
                max_tangent_force: float = math.inf, reference=None,
                max_change: float = math.inf, realisation_error=0.0,
                realised_s_mu: float = 1.0) -> ProjectionResult:
        """Nearest safe forces to ``proposed`` (6, 3) [N, world, wall on toe] at ``stance``.

        Args:
            s_mu: friction safety factor the cone is shrunk by (>= 1).
            s_tau: torque safety factor, torques within tau_max / s_tau (>= 1).
            min_normal_force: least normal force at each stance toe [N] (>= 0).
            max_normal_force, max_tangent_force: optional box on each stance toe's force in its
                contact frame, ``f_n <= max_normal_force`` and ``|f_t1|, |f_t2| <= max_tangent_force``
                [N] (``inf``: none): what an action space can express, so that the projection
                lands inside it instead of being clipped afterwards.
            reference: the forces the toes exert now, (6, 3) [N, world, wall on toe], or None.
            max_change: the rate bound, how far each component of a stance toe's force (in its
                contact frame) may be from the reference's [N] (``inf``: none).
            realisation_error: the realisation margin's radius [N], one for every toe or (6,) per
                leg (0: none): how far the realised force may miss the commanded one.
            realised_s_mu: the safety factor every force within that radius keeps (>= 1).
        """
        if not isinstance(stance, Stance):
            raise InvalidInputError(f"project() takes a planner.Stance, got {type(stance).__name__}")
        proposed = check_forces(proposed)
        for name, value, low in (("s_mu", s_mu, 1.0), ("s_tau", s_tau, 1.0),
                                 ("min_normal_force", min_normal_force, 0.0)):
            if not math.isfinite(value) or value < low:
                raise InvalidInputError(f"{name} must be a number >= {low}, got {value}")
        for name, value in (("max_normal_force", max_normal_force), ("max_tangent_force", max_tangent_force)):
            if math.isnan(value) or value <= 0:
                raise InvalidInputError(f"{name} must be a positive force [N] or inf, got {value}")
        if max_normal_force < min_normal_force:
            raise InvalidInputError(f"max_normal_force ({max_normal_force} N) is below min_normal_force "
                                    f"({min_normal_force} N): no force meets both")
        if math.isnan(max_change) or max_change <= 0:
            raise InvalidInputError(f"max_change must be a positive force [N] or inf, got {max_change}")
        radius = _radius(realisation_error)
        if not math.isfinite(realised_s_mu) or realised_s_mu < 1:
            raise InvalidInputError(f"realised_s_mu must be a number >= 1, got {realised_s_mu}")
        rate_bound = reference is not None and math.isfinite(max_change)
        if rate_bound:
            reference = check_forces(reference)
        box = ForceBox(float(max_normal_force), float(max_tangent_force))
        params = self.hexapod.params
        scale = params.weight
        mats = StanceMatrices.of(self.hexapod, stance)
        target = mats.to_local(proposed).ravel() / scale
        slope = mats.friction / s_mu
        torque_limit = params.tau_max / s_tau
        columns, signs, bounds = box.rows(len(mats.legs))
        if rate_bound:
            rate = _rate_rows(mats.to_local(reference), float(max_change))
            columns, signs, bounds = (np.concatenate(pair) for pair in zip((columns, signs, bounds), rate))
        if isinstance(radius, float):  # one radius (the filter's case: a scalar, no array work)
            realisation = radius > 0
            radius = np.full(len(mats.legs), radius) if realisation else None
        else:
            radius = radius[mats.legs]
            realisation = bool(np.any(radius > 0))
        problems = self._projection(stance, box, rate_bound, realisation)
        rows = problems.rows
        a, b = rows.fill(mats, slope, torque_limit, min_normal_force, scale)
        a[rows.extra, columns] = signs
        b[rows.extra] = bounds / scale
        if realisation:
            realised_slope = mats.friction / realised_s_mu
            rows.fill_offset_cones(a, b, realised_slope, radius * np.hypot(1.0, realised_slope) / scale)
        shortcut = _affine_shortcut(rows, a, b, target, slope)
        if shortcut is not None:
            return self._result(stance, mats, shortcut, proposed, True, 0.0, "", shortcut.solve_time)
        solution = problems.solve(a, b, -2.0 * target)
        if solution.solved:
            return self._result(stance, mats, solution, proposed, True, 0.0, "", solution.solve_time)
        if rate_bound or realisation:  # safety first: without the rate bound, then without the margin
            if rate_bound:
                result = self.project(stance, proposed, s_mu, s_tau, min_normal_force, max_normal_force,
                                      max_tangent_force, realisation_error=realisation_error,
                                      realised_s_mu=realised_s_mu)
                dropped = (f"the rate bound ({max_change:g} N per force component from the reference) "
                           "and the safe set do not meet; projected without it")
                result = dataclasses.replace(result, rate_bound_met=False)
            else:
                result = self.project(stance, proposed, s_mu, s_tau, min_normal_force, max_normal_force,
                                      max_tangent_force)
                dropped = (f"no safe forces keep S_mu >= {realised_s_mu:g} within {radius.max():g} N of "
                           "themselves (the realisation margin); projected without it")
                result = dataclasses.replace(result, realisation_bound_met=False)
            reason = f"{dropped}; {result.reason}" if result.reason else dropped
            return dataclasses.replace(result, reason=reason,
                                       solve_time=result.solve_time + solution.solve_time)
        rows, problem = self._fallback(stance, box)
        a, b = rows.fill(mats, slope, torque_limit, min_normal_force, scale)
        lever = params.femur_length + params.tibia_length  # turns a force violation into a torque one
        a[rows.torques, -1] = -lever
        a[rows.normal, -1] = -1.0
        a[rows.cone[0::3], -1] = -1.0
        a[rows.extra, -1] = -1.0
        a[rows.extra[1:], columns] = signs
        b[rows.extra[1:]] = bounds / scale
        q = np.concatenate([-2 * _PULL * target, [1.0]])
        best = problem.solve(a, b, q)
        elapsed = solution.solve_time + best.solve_time
        if not best.solved:
            reason = ("the load cannot be balanced by the stance toes at all (status "
                      f"{best.status}): check that toes stand on both walls and are not collinear")
            return ProjectionResult(False, best.status, best.solver_status, reason, proposed.copy(), 0.0,
                                    np.inf, 0.0, 0.0, elapsed, best.iterations)
        violation = float(max(best.x[-1], 0.0) * scale)
        box_text = "" if box == ForceBox() else f", inside the force box {box}"
        reason = (f"no forces satisfy the friction cone with s_mu = {s_mu}, torques within "
                  f"tau_max / s_tau = {params.tau_max / s_tau:.2f} N m and normal forces >= "
                  f"{min_normal_force} N{box_text}; the returned forces miss them by {violation:.2f} N")
        return self._result(stance, mats, best, proposed, False, violation, reason, elapsed)

    def _result(self, stance: Stance, mats: StanceMatrices, solution: Solution, proposed: np.ndarray,
                feasible: bool, violation: float, reason: str, elapsed: float) -> ProjectionResult:
        n = len(mats.legs)
        local = solution.x[:3 * n].reshape(n, 3) * self.hexapod.params.weight
        forces = mats.to_world(local)
        factors = factors_of(mats.legs, local, mats.torques(local), mats.friction,
                             self.hexapod.params.tau_max)
        correction = float(np.linalg.norm((forces - proposed)[mats.legs]))
        return ProjectionResult(feasible, solution.status, solution.solver_status, reason, forces, correction,
                                violation, factors.s_mu, factors.s_tau, elapsed, solution.iterations)


def _radius(realisation_error) -> float | np.ndarray:
    """The realisation margin's radius, validated: a float for one radius, else (6,) per leg [N]."""
    if isinstance(realisation_error, (int, float)):
        if math.isfinite(realisation_error) and realisation_error >= 0:
            return float(realisation_error)
    else:
        try:
            radius = np.asarray(realisation_error, dtype=float)
        except (TypeError, ValueError):
            radius = np.full(1, np.nan)
        if radius.shape in ((), (6,)) and np.all(np.isfinite(radius)) and np.all(radius >= 0):
            return float(radius) if radius.shape == () else radius
    raise InvalidInputError("realisation_error must be a force >= 0 [N], one or six of them (one per leg), "
                            f"got {realisation_error}")


def _rate_rows(reference_local: np.ndarray, max_change: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``-max_change <= y - reference <= max_change`` for every force component of the stance toes,
    as rows (column, sign, bound) like :meth:`ForceBox.rows`; ``reference_local`` is (n, 3) [N]."""
    flat = reference_local.ravel()
    columns = np.repeat(np.arange(len(flat)), 2)
    signs = np.tile([1.0, -1.0], len(flat))
    return columns, signs, signs * np.repeat(flat, 2) + max_change


def _layout(n: int, box: ForceBox, rate_bound: bool, realisation: bool) -> tuple[ContactRows, np.ndarray]:
    """The rows of a projection with n stance toes and their sparsity pattern (m, nx): the shared
    rows, the force box, then the rate bound; the realisation margin as second cones."""
    columns, _, _ = box.rows(n)
    if rate_bound:
        columns = np.concatenate([columns, _rate_rows(np.zeros((n, 3)), 0.0)[0]])
    rows = ContactRows(n, extra_rows=len(columns), offset_cones=realisation)
    pattern = rows.pattern()
    pattern[rows.extra, columns] = True
    return rows, pattern


def _generated(rows: ContactRows, pattern: np.ndarray) -> GeneratedProblem:
    """The generated solver of a projection laid out as ``rows`` with ``pattern``."""
    return GeneratedProblem(pattern, 6, 7 * rows.n + len(rows.extra), np.full(rows.nx, 2.0))


def build_generated_solvers(stance_legs=range(3, 7)) -> int:
    """Builds, where the cache has none, the generated solvers of the safety filter's projections
    (:mod:`planner.generated`): for these numbers of stance legs, inside its force box, with and
    without the rate bound and the realisation margin; returns how many there are. Raises
    :class:`~planner.errors.SolverUnavailableError` where they cannot be built."""
    box = ForceBox(1.0, 1.0)  # both bounds finite, as the filter's action box: the pattern, not the values
    count = 0
    for n in stance_legs:
        for rate_bound in (False, True):
            for realisation in (False, True):
                _generated(*_layout(n, box, rate_bound, realisation))
                count += 1
    return count


def _affine_shortcut(rows: ContactRows, a: np.ndarray, b: np.ndarray, target: np.ndarray,
                     slope: np.ndarray) -> Solution | None:
    """The projection onto the equilibrium plane alone, when it already meets every inequality.

    It is then the exact answer (the nearest point of a subset that contains it), for the price
    of one small linear solve instead of an interior-point run.
    """
    start = time.perf_counter()
    forces = slice(0, 3 * rows.n)
    eq = a[rows.equilibrium, forces]
    residual = eq @ target - b[rows.equilibrium]
    point = target - eq.T @ np.linalg.solve(eq @ eq.T, residual)
    local = point.reshape(rows.n, 3)
    tangential = np.hypot(local[:, 1], local[:, 2])
    # the bound most often broken first (the cone: a proposal off the safe set), the rest only then
    if not ((tangential <= slope * local[:, 0]).all() and (-local[:, 0] <= b[rows.normal]).all()
            and (np.abs(a[rows.torque_upper, forces] @ point) <= b[rows.torque_upper]).all()
            and (a[rows.extra, forces] @ point <= b[rows.extra]).all()):  # the force box
        return None
    if len(rows.offset_cone):  # the realisation margin: s = b - A y, (c'_i f_n - d_i) first
        offset = rows.offset_cone[0::3]
        if not (tangential <= b[offset] - a[offset, forces] @ point).all():
            return None
    return Solution("Solved", point, float(np.sum((point - target) ** 2)), 0, time.perf_counter() - start)


@functools.lru_cache(maxsize=8)
def _projector(params: HexapodParams) -> ForceProjector:
    return ForceProjector(Hexapod(params))


def project_forces(stance: Stance, proposed, hexapod: Hexapod | None = None, s_mu: float = DEFAULT_S_MU,
                   s_tau: float = 1.0, min_normal_force: float = DEFAULT_MIN_NORMAL_FORCE,
                   max_normal_force: float = math.inf, max_tangent_force: float = math.inf,
                   reference=None, max_change: float = math.inf, realisation_error=0.0,
                   realised_s_mu: float = 1.0) -> ProjectionResult:
    """Nearest safe forces to ``proposed`` (6, 3) [N]; see :meth:`ForceProjector.project`.

    Re-uses one :class:`ForceProjector` per robot parameter set, so repeated calls re-solve the
    same Clarabel problems instead of rebuilding them.
    """
    params = hexapod.params if hexapod is not None else HexapodParams()
    return _projector(params).project(stance, proposed, s_mu, s_tau, min_normal_force, max_normal_force,
                                      max_tangent_force, reference, max_change, realisation_error,
                                      realised_s_mu)


