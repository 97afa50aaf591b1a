"""Benchmark: the posture MICP of the obstacle scenario, 8 rounds, solved to proven optimality.

Side by side, in one run, on the same :class:`planner.posture.Formulation` (same variables, rows,
cones, big-M values and cost):

(a) the baseline: a plain cvxpy model handed to SCIP (``cp.SCIP``), as one would write it first;
(b) the same MICP built directly in SCIP through pyscipopt (``solver="scip"``, the reference);
(c) the fast path: our own branch-and-bound with Clarabel at each node (``solver="bnb"``, the default),
    with its default threads (``PostureSettings.threads``: helpers solve the nodes it takes next);
(d) the same with one thread (the same plan, node for node).

(b) and (c) add the symmetry-breaking row ``sum_j pitch[j] >= 0``, valid because the obstacle
scenario is mirror-symmetric (it keeps one of each mirrored pair of optima, so the optimal cost
is unchanged); (a) is the plain model without it.

For each it prints the time to a plan within 1 % of the optimum and the time to proven
optimality (relative gap <= 1e-4), set-up included, and their ratios to the baseline. The
machine is shared: the load average is printed, and (c)'s CPU time beside its wall time. cvxpy
gives no access to SCIP's incumbents, so the baseline's "within 1 %" is the time SCIP takes to
*prove* a 1 % gap (a second run with ``limits/gap = 0.01``), an upper bound on when it first held
such a plan; (b) and (c) record the time each incumbent was found. The optima are compared at
1e-4 relative. Paper (Gurobi, i7-8750H): 420 ms.

Run: ``python bench/posture_planner.py [--baseline-limit 120] [--repeats 5]``

``--suite`` instead times every terrain of :func:`planner.terrain_suite` at its rounds: the default
backend (the own B&B, the median of ``--suite-repeats`` runs, all of them before SCIP's, alternating
with as many runs of one thread) against
SCIP (``--scip-limit`` per terrain, once) on the same formulation, their
ratio, the nodes each searched, the relative difference of their optima (within 1e-4 where both
are proven; SCIP reports some dearer plans as optimal), and the B&B's worst and median
time against the targets (every terrain <= 420 ms, median <= 100 ms).

``--replan`` instead times re-planning (:func:`planner.replan_remaining`, what the environment's
``replan="round"`` runs at every round boundary) on every terrain of the suite: each terrain's climb
is planned, then at each round boundary the remaining rounds are planned again from that round's
posture with the body 1 cm lower and 5 mm aside (a sag, the typical measured error), warm-started
from the plan (its regions the first incumbent) against cold, (1) with the environment's time limit
(``--replan-limit``, default ``EnvSettings.replan_time_limit``) and (2) to proven optimality. It
prints per terrain the median posture time of each and the ratio warm / cold, and the median over
all re-plans against the target (<= 50 ms).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import cvxpy as cp
import numpy as np
from tqdm import tqdm

from planner import (
    PosturePlanner,
    PostureSettings,
    StartPosture,
    plan_climb,
    replan_remaining,
    scenarios,
    terrain_suite,
)
from planner.posture.footholds import clear_foothold_cache
from planner.posture.hulls import clear_hull_cache

TARGET = 0.420  # [s], the paper's Gurobi time for this problem
SUITE_MEDIAN_TARGET = 0.100  # [s], the suite's median B&B time
WHOLE_TARGET = 0.600  # [s], the target for the whole two-step plan
PAPER_WHOLE = 1.380  # [s], the paper's total (posture plus 96 force instants)
REPLAN_TARGET = 0.050  # [s], the median posture time of a re-plan
SAG = np.array([0.0, 0.005, -0.01])  # [m], the body's displacement at each re-plan's start


def cvxpy_baseline(form, rel_gap: float, time_limit: float) -> tuple[float, float, str]:
    """(seconds, cost, status) of the plain cvxpy + SCIP formulation of ``form``."""
    start = time.perf_counter()
    x = cp.Variable(form.n)
    constraints = [x >= form.lb, x <= form.ub, form.G @ x <= form.h]
    for s_index in range(len(form.socs)):
        rows = slice(3 * s_index, 3 * s_index + 3)
        constraints.append(cp.norm(form.F[rows] @ x + form.g[rows]) <= form.radius)
    on_region = {}   # (j, leg, r) -> 1 when the toe is on r: a binary, or the constant of a single option
    for (j, leg), options in form.candidates.items():
        p = x[form.toe_index(j, leg)]
        if len(options) == 1:
            a, b = form.region_rows[options[0]]
            constraints.append(a @ p <= b)
            on_region[(j, leg, options[0])] = 1.0
            continue
        h = cp.Variable(len(options), boolean=True)
        constraints.append(cp.sum(h) == 1)
        for k, r in enumerate(options):
            a, b = form.region_rows[r]
            constraints.append(a @ p <= b + form.big_m[(j, leg, r)] * (1 - h[k]))
            on_region[(j, leg, r)] = h[k]
    for k, owner in enumerate(form.clearance_owner):
        constraints.append(form.C[k] @ x <= form.c_rhs[k] + form.clearance_big_m[k] * (1 - on_region[owner]))
    cost = cp.sum(cp.multiply(form.w, cp.square(form.S @ x + form.e)))
    problem = cp.Problem(cp.Minimize(cost), constraints)
    problem.solve(solver=cp.SCIP, scip_params={"limits/gap": rel_gap, "limits/time": time_limit})
    elapsed = time.perf_counter() - start
    value = form.cost_of(np.asarray(x.value)) if x.value is not None else float("nan")
    return elapsed, value, problem.status


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-limit", type=float, default=120.0,
                        help="time limit of each baseline solve [s]; a capped run prints '>='")
    parser.add_argument("--repeats", type=int, default=5, help="runs of (b) and (c); the median is printed")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--suite", action="store_true",
                        help="time every terrain of the terrain suite instead")
    parser.add_argument("--seed", type=int, default=0, help="with --suite: the suite's seed")
    parser.add_argument("--scip-limit", type=float, default=60.0,
                        help="with --suite: SCIP's time limit per terrain [s]; a capped run prints '>='")
    parser.add_argument("--suite-repeats", type=int, default=3,
                        help="with --suite: B&B runs per terrain, the median printed (SCIP runs once)")
    parser.add_argument("--terrains", nargs="+",
                        help="with --suite or --replan: only these terrains (names)")
    parser.add_argument("--replan", action="store_true",
                        help="time re-planning at every round boundary of the suite's climbs instead")
    parser.add_argument("--replan-limit", type=float, default=0.05,
                        help="with --replan: the re-plan's time limit [s] (the environment's default)")
    args = parser.parse_args()
    if args.suite:
        suite(args)
        return
    if args.replan:
        replanning(args)
        return

    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    terrain = scenarios.obstacle()
    planner = PosturePlanner()
    form = planner.formulation(terrain, args.rounds)
    print(f"obstacle scenario, {args.rounds} rounds: {form.n} continuous, {form.n_binary} binary, "
          f"{form.n_constraints} constraints ({len(form.socs)} cones)")

    rows = []
    t_opt, cost_opt, status = cvxpy_baseline(form, 1e-4, args.baseline_limit)
    t_1pc, _, status_1pc = cvxpy_baseline(form, 1e-2, args.baseline_limit)
    print(f"baseline statuses (cvxpy): gap 1e-4 run {status!r}, gap 1e-2 run {status_1pc!r}")
    rows.append(("(a) cvxpy + SCIP (baseline)", t_1pc, t_opt, cost_opt,
                 max(t_opt, t_1pc) >= args.baseline_limit))

    threads = PostureSettings().threads
    for label, solver, n_threads in (("(b) pyscipopt SCIP, direct", "scip", 1),
                                     (f"(c) own B&B + Clarabel, {threads} thr.", "bnb", threads),
                                     ("(d) the same, 1 thread", "bnb", 1)):
        plans, cpu = [], []
        for _ in range(args.repeats if solver == "bnb" else 1):
            clear_hull_cache()   # every run a first solve, hulls and footholds included
            clear_foothold_cache()
            cpu_start = time.process_time()
            settings = PostureSettings(solver=solver, time_limit=args.baseline_limit, threads=n_threads)
            plans.append(PosturePlanner(settings=settings).plan(terrain, args.rounds))
            cpu.append(time.process_time() - cpu_start)
        proven = all(p.status == "optimal" for p in plans)
        rows.append((label, statistics.median(p.time_to_first for p in plans),
                     statistics.median(p.solve_time for p in plans), plans[0].cost, not proven))
        if solver == "bnb":
            times = ", ".join(f"{p.solve_time * 1e3:.0f}" for p in plans)
            print(f"{label[:3]} wall times of the {len(plans)} runs, in order [ms]: {times}; CPU time of "
                  f"this process, median: {statistics.median(cpu) * 1e3:.0f} ms")

    base_first, base_opt = rows[0][1], rows[0][2]
    print(f"\n{'':30s} {'to within 1 %':>14s} {'to optimality':>14s} {'ratio (1 %)':>12s} "
          f"{'ratio (opt)':>12s} {'cost':>12s}")
    for label, first, optimal, cost, capped in rows:
        mark = ">=" if capped else "  "
        print(f"{label:30s} {mark}{first * 1e3:10.0f} ms {mark}{optimal * 1e3:10.0f} ms "
              f"{first / base_first:12.4f} {optimal / base_opt:12.4f} {cost:12.6f}")
    print("(a)'s 'within 1 %' is the time to prove a 1 % gap; (b), (c) record when the incumbent came")
    reference = rows[1][3]
    for label, _, _, cost, _ in rows:
        difference = abs(cost - reference) / abs(reference)
        print(f"{label:30s} optimum {cost:.7f}, relative difference to (b) {difference:.1e}"
              f" {'(agrees at 1e-4)' if difference <= 1e-4 else '(DIFFERS at 1e-4)'}")
    fast_first, fast_opt = rows[2][1], rows[2][2]
    print(f"\ntarget <= {TARGET * 1e3:.0f} ms (paper, Gurobi): fast path {fast_first * 1e3:.0f} ms to 1 %, "
          f"{fast_opt * 1e3:.0f} ms to proven optimality: "
          f"{'met' if max(fast_first, fast_opt) <= TARGET else 'NOT met'}")
    whole_plan(args.rounds, args.repeats, baseline=rows[0][2])


def suite(args: argparse.Namespace) -> None:
    """The B&B against SCIP on every terrain of the suite (module docstring)."""
    entries = [e for e in terrain_suite(seed=args.seed) if not args.terrains or e.name in args.terrains]
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    # all the B&B's solves first, then SCIP's: a SCIP model freed during a B&B solve cost it ~0.2 s
    bnb_plans, single = [], []   # the default threads, and one thread (alternating, the same run)
    for entry in tqdm(entries, desc="B&B"):
        runs = {threads: [] for threads in (PostureSettings().threads, 1)}
        for _ in range(args.suite_repeats):
            for threads, plans in runs.items():
                settings = PostureSettings(solver="bnb", time_limit=120.0, threads=threads)
                plans.append(PosturePlanner(settings=settings).plan(entry.terrain, entry.rounds))
        median_run = [sorted(plans, key=lambda plan: plan.solve_time)[len(plans) // 2]
                      for plans in runs.values()]
        bnb_plans.append(median_run[0])
        single.append(median_run[1])
    print(f"load average after the B&B's solves: {os.getloadavg()[0]:.2f}")
    rows = []
    for entry, bnb in zip(tqdm(entries, desc="SCIP"), bnb_plans):
        scip = PosturePlanner(settings=PostureSettings(solver="scip", time_limit=args.scip_limit)).plan(
            entry.terrain, entry.rounds)
        rows.append((entry, bnb, scip))
    print(f"load average after the run: {os.getloadavg()[0]:.2f}")
    print(f"\n| terrain | rounds | binaries | B&B [ms] ({PostureSettings().threads} threads) | 1 thread [ms] "
          "| B&B relaxations | SCIP [ms] | SCIP nodes | B&B / SCIP | B&B cost - SCIP cost, relative |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    for (entry, bnb, scip), one in zip(rows, single):
        capped = scip.status != "optimal"
        # both proven within 1e-4 of the optimum: |difference| <= 1e-4; below -1e-4 SCIP mis-proved
        agree = (f"{(bnb.cost - scip.cost) / abs(scip.cost):+.1e}"
                 + ("" if not capped else " (SCIP not proven)"))
        print(f"| {entry.name} | {entry.rounds} | {bnb.n_binary} | {bnb.solve_time * 1e3:.0f}"
              f"{'' if bnb.status == 'optimal' else ' (' + str(bnb.status) + ')'} | "
              f"{one.solve_time * 1e3:.0f} | {bnb.nodes} | "
              f"{'>=' if capped else ''}{scip.solve_time * 1e3:.0f} | {scip.nodes} | "
              f"{bnb.solve_time / scip.solve_time:.3f} | {agree} |")
    times = [bnb.solve_time for _, bnb, _ in rows]
    worst = max(range(len(rows)), key=lambda k: times[k])
    median = statistics.median(times)
    total_bnb, total_scip = sum(times), sum(scip.solve_time for _, _, scip in rows)
    print(f"\nB&B worst {times[worst] * 1e3:.0f} ms ({rows[worst][0].name}), median {median * 1e3:.0f} ms; "
          f"all terrains {total_bnb:.1f} s against SCIP's {total_scip:.1f} s ({total_bnb / total_scip:.3f}x)")
    alone = [plan.solve_time for plan in single]
    print(f"with 1 thread: worst {max(alone) * 1e3:.0f} ms, median {statistics.median(alone) * 1e3:.0f} ms, "
          f"all {sum(alone):.1f} s ({sum(alone) / total_bnb:.2f}x the default's time)")
    within = sum(t <= TARGET for t in times)
    print(f"targets: every terrain <= {TARGET * 1e3:.0f} ms: {'met' if times[worst] <= TARGET else 'NOT met'}"
          f" ({within} of {len(times)}); median <= {SUITE_MEDIAN_TARGET * 1e3:.0f} ms: "
          f"{'met' if median <= SUITE_MEDIAN_TARGET else 'NOT met'}")


def replanning(args: argparse.Namespace) -> None:
    """Re-plans at every round boundary of the suite's climbs, warm against cold (module docstring)."""
    entries = [e for e in terrain_suite(seed=args.seed) if not args.terrains or e.name in args.terrains]
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    rows = []
    for entry in tqdm(entries, desc="terrains"):
        plan = plan_climb(entry.terrain, entry.rounds)
        if not plan.found:
            rows.append((entry, None))
            continue
        runs = {key: [] for key in ("warm", "cold", "warm proven", "cold proven")}
        for done in range(1, plan.rounds):
            start = StartPosture(plan.com[done] + SAG, plan.rpy[done], plan.toes[done], plan.regions[done])
            for warm in (True, False):
                label = "warm" if warm else "cold"
                for key, limit in ((label, args.replan_limit), (label + " proven", 60.0)):
                    runs[key].append(replan_remaining(plan, done, start, warm=warm, time_limit=limit))
        rows.append((entry, runs))
    print(f"load average after the run: {os.getloadavg()[0]:.2f}")
    print(f"\n| terrain | re-plans | warm [ms] | cold [ms] | warm / cold | found warm, cold | proven within "
          f"{args.replan_limit * 1e3:.0f} ms | to optimality warm [ms] | cold [ms] | warm / cold |\n"
          "|---|---|---|---|---|---|---|---|---|---|")
    every: dict[str, list[float]] = {key: [] for key in ("warm", "cold", "warm proven", "cold proven")}
    for entry, runs in rows:
        if runs is None:
            print(f"| {entry.name} | (no plan at its rounds) |||||||||")
            continue
        median = {}
        for key, results in runs.items():
            times = [r.posture_time for r in results]
            every[key] += times
            median[key] = statistics.median(times)
        found = [sum(r.found for r in runs[key]) for key in ("warm", "cold")]
        proven = sum(r.status == "optimal" for r in runs["warm"])
        n = len(runs["warm"])
        print(f"| {entry.name} | {n} | {median['warm'] * 1e3:.0f} | {median['cold'] * 1e3:.0f} | "
              f"{median['warm'] / median['cold']:.2f} | {found[0]}, {found[1]} of {n} | {proven} of {n} | "
              f"{median['warm proven'] * 1e3:.0f} | {median['cold proven'] * 1e3:.0f} | "
              f"{median['warm proven'] / median['cold proven']:.2f} |")
    overall = {key: statistics.median(times) for key, times in every.items()}
    print(f"\nover all {len(every['warm'])} re-plans, median posture time: warm "
          f"{overall['warm'] * 1e3:.0f} ms, cold {overall['cold'] * 1e3:.0f} ms (limit "
          f"{args.replan_limit * 1e3:.0f} ms); to proven optimality "
          f"warm {overall['warm proven'] * 1e3:.0f} ms, cold {overall['cold proven'] * 1e3:.0f} ms "
          f"({overall['warm proven'] / overall['cold proven']:.2f}x), worst "
          f"{max(every['warm proven']) * 1e3:.0f} ms")
    print(f"target: median re-plan <= {REPLAN_TARGET * 1e3:.0f} ms: "
          f"{'met' if overall['warm'] <= REPLAN_TARGET else 'NOT met'} with the limit; "
          f"{'met' if overall['warm proven'] <= REPLAN_TARGET else 'NOT met'} to proven optimality")


def whole_plan(rounds: int, repeats: int, baseline: float) -> None:
    """The whole two-step plan: the posture MICP (fast path) plus the force SOCP at every instant."""
    times, plan = [], None
    for _ in range(repeats):
        clear_hull_cache()
        clear_foothold_cache()
        start = time.perf_counter()
        plan = plan_climb(scenarios.obstacle(), rounds, posture=PostureSettings(solver="bnb"))
        times.append(time.perf_counter() - start)
    total = statistics.median(times)
    print()
    print(f"whole two-step plan (posture B&B + {plan.n_instants} force instants), median of {repeats}: "
          f"{total * 1e3:.0f} ms (posture {plan.statistics.posture_time * 1e3:.0f} ms, forces "
          f"{plan.statistics.force_time * 1e3:.0f} ms), status {plan.status}; ratio to the baseline's "
          f"posture alone {total / baseline:.4f}")
    print(f"target <= {WHOLE_TARGET * 1e3:.0f} ms (paper, Gurobi: {PAPER_WHOLE * 1e3:.0f} ms): "
          f"{'met' if total <= WHOLE_TARGET else 'NOT met'}")


if __name__ == "__main__":
    main()
