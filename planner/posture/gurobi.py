"""The posture MICP in Gurobi (``solver="gurobi"``): only when asked for, and only with a full
licence (the pip licence is limited to 2000 variables and constraints, and to 200 variables once a
cone appears, which this problem exceeds)."""

from __future__ import annotations

import time

import numpy as np

from planner.errors import SolverUnavailableError
from planner.posture.formulation import Formulation
from planner.posture.result import PosturePlan, found_plan, not_found_plan
from planner.status import Status


def solve_gurobi(form: Formulation, rel_gap: float, time_limit: float, warm_start: PosturePlan | None,
                 start: float) -> PosturePlan:
    """Solve the MICP with Gurobi; needs gurobipy and a full licence (the pip licence is too small)."""
    try:
        import gurobipy as gp
    except ImportError as err:
        raise SolverUnavailableError("solver='gurobi' needs gurobipy and a full Gurobi licence; "
                                     "use solver='bnb' (default) or solver='scip'") from err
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
                                     "licence cannot hold it. Use solver='bnb' or 'scip'") from err
    if model.SolCount == 0:
        if model.Status == gp.GRB.INFEASIBLE:
            return not_found_plan(form, Status.INFEASIBLE, form.infeasible_reason(), "micp", "gurobi", start)
        return not_found_plan(form, Status.TIME_LIMIT, f"Gurobi status {model.Status} without a plan",
                              "micp", "gurobi", start)
    values = np.asarray(x.X)
    choice = {}
    for (j, leg), options in form.candidates.items():
        choice[(j, leg)] = options[0] if len(options) == 1 else max(
            options, key=lambda r: binaries[(j, leg, r)].X)
    gap = float(model.MIPGap)
    proven = model.Status == gp.GRB.OPTIMAL
    return found_plan(form, values, choice, status=Status.OPTIMAL if proven else Status.FEASIBLE,
                     reason="" if proven else f"Gurobi stopped at gap {gap:.2e}", method="micp",
                     solver="gurobi", gap=gap, start=start, nodes=int(model.NodeCount))
