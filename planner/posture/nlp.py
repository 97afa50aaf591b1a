"""The posture problem as an NLP with exact rotations (paper IV-A, last paragraph), by CasADi + IPOPT
(``method="nlp"``).

Same variables, step bounds, cost, gait and leg clearance as the MICP
(:class:`~planner.posture.formulation.Formulation`), but the region of every toe in every round is
given (e.g. the MICP's choice) and the workspace constraint (and the hips' clearance rows) use the
exact rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` of :func:`planner.model.rotation.rotation_entries`:

    ||toes[j, i] - com[b] - R(rpy[b]) v_i||^2 <= workspace_radius^2

which is non-convex in ``rpy``, so IPOPT returns a local optimum, started from the MICP's plan
when there is one. Use it when the body rotates more than the ~10 deg for which eq. 9 is good.
"""

from __future__ import annotations

import time

import numpy as np

from planner.errors import SolverUnavailableError
from planner.legs import N_LEGS
from planner.model.rotation import rotation_entries, rotation_matrix
from planner.posture.formulation import COM, RPY, Formulation
from planner.posture.result import PosturePlan, found_plan, not_found_plan, region_choice_from_names
from planner.status import Status

_FEASIBILITY_TOL = 1e-6


def _rotation(rpy):
    """The exact rotation matrix of CasADi symbols ``rpy`` (3,)."""
    import casadi as ca

    rows = rotation_entries(rpy[0], rpy[1], rpy[2], cos=ca.cos, sin=ca.sin)
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def solve_nlp(form: Formulation, assignment, guess: PosturePlan | None, time_limit: float,
              start: float) -> PosturePlan:
    """Solve the postures with exact rotations for a fixed region ``assignment`` (M tuples of 6 names).

    Args:
        form: the problem (see :class:`~planner.posture.formulation.Formulation`).
        assignment: the region name of each toe in rounds 1..M.
        guess: a plan to start IPOPT from (e.g. the MICP's), or None for a straight-line guess.
        time_limit: IPOPT's wall-time limit [s].
        start: ``time.perf_counter()`` when the caller started, for ``solve_time``.
    """
    try:
        import casadi as ca
    except ImportError as err:  # pragma: no cover - a dependency of the package
        raise SolverUnavailableError("method='nlp' needs casadi: pip install casadi") from err
    choice = region_choice_from_names(form, assignment)
    x = ca.SX.sym("x", form.n)

    def linear(matrix, row):
        lo, hi = matrix.indptr[row], matrix.indptr[row + 1]
        return sum(float(v) * x[int(c)] for c, v in zip(matrix.indices[lo:hi], matrix.data[lo:hi]))

    constraints, lower, upper = [], [], []
    for r in range(form.G.shape[0]):
        constraints.append(linear(form.G, r))
        lower.append(-np.inf)
        upper.append(form.h[r])
    for soc in form.socs:
        toe = x[form.toe_index(soc.toe_round, soc.leg).tolist()]
        if soc.body_round >= 1:
            com = x[form.index(soc.body_round, COM).tolist()]
            rpy = x[form.index(soc.body_round, RPY).tolist()]
            hip = com + _rotation(rpy) @ ca.DM(form.centers[soc.leg])
        else:
            hip = ca.DM(form.q0[COM] + rotation_matrix(form.q0[RPY]) @ form.centers[soc.leg])
        d = toe - hip
        constraints.append(ca.dot(d, d))
        lower.append(-np.inf)
        upper.append(form.radius**2)
    for (j, leg), r in choice.items():
        toe = x[form.toe_index(j, leg).tolist()]
        a, b = form.region_rows[r]
        # rows: polygon edges, then n.p <= d and -n.p <= -d (the plane, kept as an equality)
        for row, rhs in zip(a[:-2], b[:-2]):
            constraints.append(ca.dot(ca.DM(row), toe))
            lower.append(-np.inf)
            upper.append(rhs)
        constraints.append(ca.dot(ca.DM(a[-2]), toe))
        lower.append(b[-2])
        upper.append(b[-2])
    hips = form.params.hip_positions()
    for (j, leg, r), point in zip(form.clearance_owner, form.clearance_points):
        if choice[(j, leg)] != r:
            continue
        kind, at, point_leg, n, bound = point.kind, point.round, point.leg, point.normal, point.bound
        if kind == "toe":
            point = x[form.toe_index(at, point_leg).tolist()]
        else:
            point = x[form.index(at, COM).tolist()]
            if kind == "hip":
                point = point + _rotation(x[form.index(at, RPY).tolist()]) @ ca.DM(hips[point_leg])
        constraints.append(ca.dot(ca.DM(n), point))
        lower.append(-np.inf)
        upper.append(bound)
    p_coo = form.P.tocoo()
    cost = sum(float(v) * x[int(i)] * x[int(k)] for i, k, v in zip(p_coo.row, p_coo.col, p_coo.data))
    cost += sum(float(form.c[k]) * x[k] for k in np.flatnonzero(form.c)) + form.const

    x0 = _initial_guess(form, choice, guess)
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
               "ipopt.max_cpu_time": float(max(time_limit - (time.perf_counter() - start), 0.05)),
               "ipopt.tol": 1e-9, "ipopt.constr_viol_tol": 1e-8}
    solver = ca.nlpsol("posture_nlp", "ipopt", {"x": x, "f": cost, "g": ca.vertcat(*constraints)}, options)
    solution = solver(x0=x0, lbx=form.lb, ubx=form.ub, lbg=np.array(lower), ubg=np.array(upper))
    stats = solver.stats()
    values = np.asarray(solution["x"]).ravel()
    g = np.asarray(solution["g"]).ravel()
    violation = max(float(np.max(np.maximum(g - np.array(upper), 0.0))),
                    float(np.max(np.maximum(np.array(lower) - g, 0.0))),
                    float(np.max(np.maximum(form.lb - values, 0.0))),
                    float(np.max(np.maximum(values - form.ub, 0.0))))
    status = stats.get("return_status", "unknown")
    # the workspace rows are squared distances [m^2]; the tolerance on them is correspondingly small
    if status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and violation <= _FEASIBILITY_TOL:
        return found_plan(form, values, choice, status=Status.OPTIMAL, reason="local optimum (IPOPT)",
                          method="nlp", solver="ipopt", gap=0.0, start=start)
    if status == "Infeasible_Problem_Detected":
        return not_found_plan(form, Status.INFEASIBLE,
                              "IPOPT found the postures infeasible with exact rotations for this region "
                              "assignment; try another assignment or more rounds", "nlp", "ipopt", start)
    return not_found_plan(form, Status.SOLVER_ERROR,
                          f"IPOPT stopped with {status!r} (violation {violation:.1e})", "nlp", "ipopt", start)


def _initial_guess(form: Formulation, choice, guess: PosturePlan | None) -> np.ndarray:
    if guess is not None and guess.found and guess.rounds == form.rounds:
        return form.vector_of(guess.com, guess.rpy, guess.toes)
    goal = form.goal.copy()
    goal[RPY] = 0.0
    x0 = []
    for j in range(1, form.rounds + 1):
        q = form.q0 + (goal - form.q0) * j / form.rounds
        for leg in range(N_LEGS):
            region = form.regions[choice[(j, leg)]]
            n, d = region.plane()
            toe = q[6 + 3 * leg:9 + 3 * leg]
            q[6 + 3 * leg:9 + 3 * leg] = toe - (n @ toe - d) * n
        x0.append(q)
    return np.clip(np.concatenate(x0), form.lb, form.ub)
