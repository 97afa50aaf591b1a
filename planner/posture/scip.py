"""The posture MICP in SCIP, built directly through pyscipopt (no modelling layer): the reference
backend (``solver="scip"``)."""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from planner.errors import SolverUnavailableError
from planner.posture.formulation import RPY, Formulation
from planner.posture.result import PosturePlan, found_plan, not_found_plan, time_to_within
from planner.status import Status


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
        model.addCons(quicksum(x[form.index(j, RPY)[1]] for j in range(1, form.rounds + 1)) >= 0)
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
            return not_found_plan(form, Status.INFEASIBLE, form.infeasible_reason(), "micp", "scip", start)
        return not_found_plan(form, Status.TIME_LIMIT if status == "timelimit" else Status.SOLVER_ERROR,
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
    return found_plan(form, values, choice, status=Status.OPTIMAL if proven else Status.FEASIBLE,
                     reason="" if proven else f"SCIP stopped ({status}) at relative gap {gap:.2e}",
                     method="micp", solver="scip", gap=gap, start=start,
                     time_to_first=time_to_within(history, cost), nodes=int(model.getNNodes()))


def _add_rows(model, quicksum, x, matrix: sp.csr_matrix, rhs: np.ndarray) -> None:
    for r in range(matrix.shape[0]):
        lo, hi = matrix.indptr[r], matrix.indptr[r + 1]
        model.addCons(quicksum(v * x[c] for c, v in zip(matrix.indices[lo:hi], matrix.data[lo:hi])) <= rhs[r])


def _scip_warm_start(model, form, x, binaries, epigraph, plan: PosturePlan) -> None:
    solution = model.createSol()
    values = form.vector_of(plan.com, plan.rpy, plan.toes)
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
