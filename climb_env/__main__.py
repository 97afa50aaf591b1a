"""Command line of the environment.

    python -m climb_env make-plans                 # re-plan the built-in scenarios' shipped plans
    python -m climb_env demo --scenario steps --video out.gif
    python -m climb_env compare-plan --scenario steps --plot compare.png

``demo`` plays the expert (the force planner at the measured stance) and writes a GIF;
``compare-plan`` plays it and compares the simulated torques, friction use and normal forces
with the plan's (the paper's Fig. 5). The work is done in :mod:`climb_env.studies`.
"""

from __future__ import annotations

import argparse
import sys

from planner import scenarios


def make_plans(args: argparse.Namespace) -> int:
    from climb_env.plan_store import PLAN_DIR, make_plans

    plans = make_plans(args.scenario or None)
    for name, plan in plans.items():
        print(f"{name}: {plan.rounds} rounds, {plan.n_instants} instants, "
              f"posture {plan.statistics.posture_time:.1f} s -> {PLAN_DIR / (name + '.json')}")
    return 0


def _make_env(args: argparse.Namespace, render_mode: str | None = None):
    from climb_env import TwoWallClimbEnv

    return TwoWallClimbEnv(args.scenario, mu=args.mu, render_mode=render_mode)


def demo(args: argparse.Namespace) -> int:
    from climb_env.studies import play_expert, save_gif

    env = _make_env(args, "rgb_array" if args.video else None)
    frames, steps, info = play_expert(env, args.seed, args.every if args.video else None)
    env.close()
    print(f"{args.scenario}: {steps} steps ({steps * env.sim.control_dt:.1f} s simulated), "
          f"{info.get('termination_reason', 'time limit')}; largest loaded-toe slip "
          f"{1e3 * info['max_slip']:.1f} mm")
    if args.video:
        save_gif(frames, args.video, args.every * env.sim.control_dt / args.speed)
        print(f"{len(frames)} frames written to {args.video}")
    return 0 if info["is_success"] else 1


def compare_plan(args: argparse.Namespace) -> int:
    from climb_env.studies import agreement, agreement_report, plot_against_plan, simulate_against_plan

    env = _make_env(args)
    record = simulate_against_plan(env, args.seed)
    env.close()
    print(agreement_report(args.scenario, env.plan, record, agreement(env.plan, record)))
    if args.plot:
        plot_against_plan(env.plan, record, args.plot, title=args.scenario)
        print(f"plot written to {args.plot}")
    return 0 if record["info"].get("is_success") else 1


def validate_feasibility(args: argparse.Namespace) -> int:
    from climb_env.studies import feasibility_summary, validate_feasibility

    print(feasibility_summary(validate_feasibility(args.grid, count=args.samples, seed=args.seed)))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m climb_env", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_make = sub.add_parser("make-plans", help="plan the built-in scenarios and write climb_env/plans/*.json")
    p_make.add_argument("--scenario", action="append", choices=sorted(scenarios.BUILT_IN),
                        help="only this scenario (repeatable); default: all")
    p_make.set_defaults(run=make_plans)
    for name, run, text in (("demo", demo, "play the expert, optionally writing a GIF"),
                            ("compare-plan", compare_plan,
                             "play the expert and compare simulated torques, mu_c and forces with the plan")):
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("--scenario", choices=sorted(scenarios.BUILT_IN), default="steps",
                       help="built-in walls (their shipped plan)")
        p.add_argument("--mu", type=float, help="override the walls' friction coefficient")
        p.add_argument("--seed", type=int, default=0, help="reset seed")
        p.set_defaults(run=run)
        if name == "demo":
            p.add_argument("--video", help="write a GIF here (e.g. out.gif)")
            p.add_argument("--every", type=int, default=6, help="record one frame every this many steps")
            p.add_argument("--speed", type=float, default=4.0, help="playback speed-up of the GIF")
        else:
            p.add_argument("--plot", default="compare_plan.png", help="write the torque / mu_c plot here")
    text = "run the expert on sampled points of a feasibility grid and compare with the planner's labels"
    p_check = sub.add_parser("validate-feasibility", help=text, description=text)
    p_check.add_argument("--grid", default="docs/feasibility.json",
                         help="a grid written by `python -m planner feasibility --save`")
    p_check.add_argument("--samples", type=int, default=12, help="grid points to simulate")
    p_check.add_argument("--seed", type=int, default=0, help="sampling and reset seed")
    p_check.set_defaults(run=validate_feasibility)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
