"""Command line of the environment: ``python -m climb_env {make-plans, demo, compare-plan} --help``."""

from __future__ import annotations

import argparse
import sys

from planner import scenarios


def make_plans(args: argparse.Namespace) -> int:
    from climb_env.plan_store import PLAN_DIR, make_plans

    plans = make_plans(args.scenario or None)
    for name, plan in plans.items():
        print(f"{name}: {plan.rounds} rounds, {plan.n_instants} instants, "
              f"posture {plan.stats['posture_time']:.1f} s -> {PLAN_DIR / (name + '.json')}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m climb_env", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_make = sub.add_parser("make-plans", help="plan the built-in scenarios and write climb_env/plans/*.json")
    p_make.add_argument("--scenario", action="append", choices=sorted(scenarios.BUILT_IN),
                        help="only this scenario (repeatable); default: all")
    p_make.set_defaults(run=make_plans)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
