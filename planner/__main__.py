"""Command line of the planner: ``python -m planner demo`` (more subcommands build on it)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from planner.force import DEFAULT_S_MU, ForcePlanner
from planner.nominal import nominal_stance
from planner.robot import LEG_NAMES, Hexapod


def demo(args: argparse.Namespace) -> int:
    hexapod = Hexapod()
    mask = np.ones(6, dtype=bool)
    if args.lift:
        mask[LEG_NAMES.index(args.lift)] = False
    stance = nominal_stance(hexapod, wall_gap=args.gap, mu=args.mu, in_stance=mask)
    planner = ForcePlanner(hexapod, s_mu=args.s_mu, normal_weight=args.normal_weight)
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
        tangential = np.hypot(*result.forces_local[leg, 1:])
        mu_c = tangential / result.forces_local[leg, 0] if mask[leg] else 0.0
        print(f"{name:>4} {f[0]:8.2f} {f[1]:8.2f} {f[2]:8.2f} {result.forces_local[leg, 0]:8.2f} "
              f"{mu_c:6.3f} {tau[0]:9.2f} {tau[1]:9.2f} {tau[2]:9.2f}")
    total = result.forces.sum(axis=0)
    print(f"sum of forces {np.round(total, 3).tolist()} N (m g = {hexapod.params.weight:.3f} N)")
    print(f"S_mu = {result.s_mu:.3f} (mu_c = {result.mu_c:.3f})   S_tau = {result.s_tau:.3f} "
          f"(tau_c = {result.tau_c:.2f} N m)   solved in {result.solve_time * 1e3:.2f} ms, "
          f"{result.iterations} iterations")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m planner", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_demo = sub.add_parser("demo", help="solve the force planner for a nominal stance and print it")
    p_demo.add_argument("--gap", type=float, default=1.23, help="distance between the walls [m]")
    p_demo.add_argument("--mu", type=float, default=1.0, help="friction coefficient")
    p_demo.add_argument("--s-mu", type=float, default=DEFAULT_S_MU, help="friction safety factor S_mu")
    p_demo.add_argument("--normal-weight", type=float, default=0.1,
                        help="w times m g: worth of one robot weight of normal force")
    p_demo.add_argument("--lift", choices=LEG_NAMES, help="lift this leg (5 legs in stance)")
    p_demo.set_defaults(run=demo)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
