"""Command line of the planner: ``python -m planner demo | plan | feasibility | build-solvers``
(``--help`` on each).

    python -m planner demo                        # one force plan on the nominal stance, printed
    python -m planner plan --scenario obstacle    # postures, then forces at every gait instant
    python -m planner feasibility                 # the (alpha, mu) map of angled walls
    python -m planner build-solvers               # the safety filter's generated solvers, ahead of use
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from planner import (
    DEFAULT_S_MU,
    LEG_NAMES,
    ForcePlanner,
    ForceSettings,
    Hexapod,
    PostureSettings,
    nominal_stance,
    scenarios,
)


def demo(args: argparse.Namespace) -> int:
    hexapod = Hexapod()
    mask = np.ones(6, dtype=bool)
    if args.lift:
        mask[LEG_NAMES.index(args.lift)] = False
    stance = nominal_stance(hexapod, wall_gap=args.gap, mu=args.mu, in_stance=mask)
    planner = ForcePlanner(hexapod, ForceSettings(s_mu=args.s_mu, normal_weight=args.normal_weight))
    result = planner.solve(stance)
    print(f"Nominal stance between walls {args.gap} m apart, mu = {args.mu}, S_mu = {args.s_mu}, "
          f"normal_weight = {args.normal_weight}" + (f", {args.lift} lifted" if args.lift else ""))
    if not result.found:
        print(f"no force plan: {result.reason}")
        return 1
    print(f"{'leg':>4} {'f_x':>8} {'f_y':>8} {'f_z':>8} {'f_n':>8} {'mu_c':>6} "
          f"{'tau_coxa':>9} {'tau_femur':>9} {'tau_tibia':>9}   [N, N m]")
    for leg, name in enumerate(LEG_NAMES):
        f, tau = result.forces[leg], result.torques[leg]
        print(f"{name:>4} {f[0]:8.2f} {f[1]:8.2f} {f[2]:8.2f} {result.forces_local[leg, 0]:8.2f} "
              f"{result.mu_c_per_leg[leg]:6.3f} {tau[0]:9.2f} {tau[1]:9.2f} {tau[2]:9.2f}")
    total = result.forces.sum(axis=0)
    print(f"sum of forces {np.round(total, 3).tolist()} N (m g = {hexapod.params.weight:.3f} N)")
    print(f"S_mu = {result.s_mu:.3f} (mu_c = {result.mu_c:.3f})   S_tau = {result.s_tau:.3f} "
          f"(tau_c = {result.tau_c:.2f} N m)   solved in {result.solve_time * 1e3:.2f} ms, "
          f"{result.iterations} iterations")
    return 0


def plan(args: argparse.Namespace) -> int:
    from planner import Terrain, plan_climb

    terrain = Terrain.load(args.terrain) if args.terrain else scenarios.by_name(args.scenario)
    if args.mu is not None:
        terrain = terrain.with_mu(args.mu)
    hexapod = Hexapod()
    rounds = args.rounds
    if rounds is None:
        rounds = 6 if args.terrain else scenarios.ROUNDS[args.scenario]
    posture = PostureSettings(interleaved=args.interleaved, method=args.method, solver=args.solver,
                              time_limit=args.time_limit)
    force = ForceSettings(s_mu=args.s_mu, normal_weight=args.normal_weight, min_s_tau=args.min_s_tau)
    result = plan_climb(terrain, rounds, hexapod=hexapod, posture=posture, force=force, progress=True)
    print(result.statistics_table())
    if args.save:
        result.save(args.save)
        print(f"plan saved to {args.save}")
    if args.plot and result.rounds:
        from planner.plots import plot_plan

        plot_plan(result, args.plot)
        print(f"plot saved to {args.plot}")
    return 0 if result.found else 1


def feasibility(args: argparse.Namespace) -> int:
    from planner.feasibility import LABELS, feasibility_grid, parse_range
    from planner.parallel import backend_from

    grid = feasibility_grid(parse_range(args.alpha), parse_range(args.mu), payload=args.payload,
                            rounds=args.rounds, climb=args.climb, backend=backend_from(args))
    counts = {label.label: int((grid.labels == k).sum()) for k, label in enumerate(LABELS)}
    print(f"{grid.labels.size} grid points: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    grid.save(args.save)
    grid.plot(args.plot)
    print(f"grid saved to {args.save}, figure to {args.plot}")
    return 0


def build_solvers(args: argparse.Namespace) -> int:
    import time

    from planner.errors import SolverUnavailableError
    from planner.force.projection import build_generated_solvers
    from planner.generated import cache_dir

    start = time.perf_counter()
    try:
        count = build_generated_solvers()
    except SolverUnavailableError as error:
        print(f"no generated solvers: {error}; the safety filter solves with Clarabel", file=sys.stderr)
        return 1
    print(f"{count} generated solvers in {cache_dir()} ({time.perf_counter() - start:.1f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    from planner.parallel import add_backend_arguments
    from planner.posture import METHODS, SOLVERS

    parser = argparse.ArgumentParser(prog="python -m planner", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_demo = sub.add_parser("demo", help="solve the force planner for a nominal stance and print it")
    p_demo.add_argument("--gap", type=float, default=scenarios.WALL_GAP,
                        help="distance between the walls [m]")
    p_demo.add_argument("--mu", type=float, default=1.0, help="friction coefficient")
    p_demo.add_argument("--s-mu", type=float, default=DEFAULT_S_MU, help="friction safety factor S_mu")
    p_demo.add_argument("--normal-weight", type=float, default=0.1,
                        help="w times m g: worth of one robot weight of normal force")
    p_demo.add_argument("--lift", choices=LEG_NAMES, help="lift this leg (5 legs in stance)")
    p_demo.set_defaults(run=demo)

    p_plan = sub.add_parser("plan", help="plan a climb (postures, then forces at every gait instant)")
    p_plan.add_argument("--scenario", choices=sorted(scenarios.BUILT_IN), default="parallel",
                        help="built-in walls")
    p_plan.add_argument("--terrain", help="a terrain file (JSON or YAML) instead of a built-in scenario")
    p_plan.add_argument("--rounds", type=int, default=None,
                        help="number of postures M to plan (default: the scenario's "
                             "planner.scenarios.ROUNDS, 6 for a terrain file)")
    p_plan.add_argument("--method", choices=METHODS, default="micp", help="posture planner method")
    p_plan.add_argument("--solver", choices=SOLVERS, default="bnb",
                        help="MICP solver: the own branch-and-bound (default), SCIP (the reference), "
                             "gurobi (only with a full licence)")
    p_plan.add_argument("--time-limit", type=float, default=300.0,
                        help="posture solver time limit [s] (obstacle's 12 rounds: ~2 s with bnb, "
                             "~90 s with SCIP)")
    p_plan.add_argument("--mu", type=float, help="override the terrain's friction coefficient")
    p_plan.add_argument("--s-mu", type=float, default=DEFAULT_S_MU, help="friction safety factor S_mu")
    p_plan.add_argument("--normal-weight", type=float, default=0.1, help="force planner weight (w m g)")
    p_plan.add_argument("--min-s-tau", type=float, default=1.0, help="least torque safety factor")
    p_plan.add_argument("--interleaved", action="store_true",
                        help="the paper's lift-push-lift gait (a stricter posture problem)")
    p_plan.add_argument("--plot", help="write the Fig. 1 view and the torque / mu_c curves to this PNG")
    p_plan.add_argument("--save", help="write the plan to this JSON file")
    p_plan.set_defaults(run=plan)

    p_feas = sub.add_parser("feasibility", help="label the (alpha, mu) grid of angled walls (paper Fig. 8)")
    p_feas.add_argument("--alpha", default="0:40:2", help="wall angles [deg], start:stop:step or a,b,c")
    p_feas.add_argument("--mu", default="0.2:1.5:0.05", help="friction coefficients, start:stop:step or list")
    p_feas.add_argument("--payload", type=float, default=0.0, help="extra mass carried [kg]")
    p_feas.add_argument("--rounds", type=int, default=2, help="rounds planned at each point")
    p_feas.add_argument("--climb", type=float, default=0.2, help="height climbed at each point [m]")
    add_backend_arguments(p_feas)
    p_feas.add_argument("--save", default="feasibility.json", help="where to write the grid (JSON)")
    p_feas.add_argument("--plot", default="feasibility.png", help="where to draw the regions (PNG)")
    p_feas.set_defaults(run=feasibility)
    p_build = sub.add_parser("build-solvers", help="generate and compile the safety projection's QOCO "
                             "solvers (SafetyFilter(solver='generated')) into their cache ahead of use")
    p_build.set_defaults(run=build_solvers)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
