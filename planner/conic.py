"""Clarabel, the conic solver of the force problems and of the posture branch-and-bound's nodes:
its settings, a problem re-solved through data updates, and what it returns in the planner's
status vocabulary (:class:`~planner.status.Status`)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from planner.status import Status


def clarabel_settings(*, presolve: bool = True, equilibrate: bool = True,
                      tolerance: float | None = None) -> clarabel.DefaultSettings:
    """Clarabel's settings as the planner uses them: quiet, and without iterative refinement, which
    costs a third of a solve on these small, well-scaled problems (the tests check equilibrium and
    the cones to 1e-6 relative without it).

    Args:
        presolve: off keeps every row, so that data updates of a built solver stay allowed.
        equilibrate: off saves ~25 % of a posture node's solve (measured on the obstacle MICP).
        tolerance: the gap and feasibility tolerances (None: Clarabel's defaults).
    """
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = presolve
    settings.equilibrate_enable = equilibrate
    settings.iterative_refinement_enable = False
    if tolerance is not None:
        settings.tol_gap_rel = settings.tol_gap_abs = settings.tol_feas = tolerance
    return settings


def status_of(solver_status: str) -> Status:
    """The planner's status for a Clarabel status string (``"Solved"`` -> ``Status.OPTIMAL``)."""
    if solver_status in ("Solved", "AlmostSolved"):
        return Status.OPTIMAL
    if solver_status.endswith("Infeasible"):
        return Status.INFEASIBLE
    return Status.SOLVER_ERROR


@dataclass(frozen=True)
class Solution:
    """What Clarabel returned: its status string, primal x, objective, iterations and wall time [s]."""

    solver_status: str
    x: np.ndarray
    objective: float
    iterations: int
    solve_time: float

    @property
    def status(self) -> Status:
        return status_of(self.solver_status)

    @property
    def solved(self) -> bool:
        return self.status is Status.OPTIMAL


class ClarabelProblem:
    """``min 1/2 x^T P x + q^T x  s.t.  b - A x in K`` with fixed cones and sparsity pattern.

    ``pattern`` (m, nx) marks every entry of A that may be non-zero (zeros included) and
    ``p_diagonal`` (nx,) is the fixed diagonal of P; :meth:`solve` takes the dense A, b, q of one
    instance and re-solves the one Clarabel solver with them (built on the first call, updated in
    place afterwards through ``DefaultSolver.update``: no rebuild per instance).
    """

    def __init__(self, pattern: np.ndarray, cones: list, p_diagonal: np.ndarray,
                 settings: clarabel.DefaultSettings | None = None) -> None:
        self._cols, self._rows = np.nonzero(pattern.T)  # column-major order: CSC data order
        indptr = np.concatenate([[0], np.cumsum(pattern.sum(axis=0))])
        self._a = sp.csc_matrix((np.ones(len(self._rows)), self._rows, indptr), shape=pattern.shape)
        self._p = sp.diags(p_diagonal, format="csc")
        self._cones = cones
        self._settings = settings or clarabel_settings(presolve=False)
        self._solver = None
        self.n_variables, self.n_constraints = pattern.shape[1], pattern.shape[0]

    def solve(self, a_dense: np.ndarray, b: np.ndarray, q: np.ndarray) -> Solution:
        start = time.perf_counter()
        data = a_dense[self._rows, self._cols]
        if self._solver is None:
            self._a.data[:] = data
            self._solver = clarabel.DefaultSolver(self._p, q, self._a, b, self._cones, self._settings)
        else:
            self._solver.update(q=q, A=data, b=b)
        result = self._solver.solve()
        return Solution(str(result.status), np.asarray(result.x), float(result.obj_val),
                        int(result.iterations), time.perf_counter() - start)
