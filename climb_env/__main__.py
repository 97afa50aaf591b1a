"""Command line of the environment.

    python -m climb_env make-plans                 # re-plan the built-in scenarios' shipped plans
    python -m climb_env demo --scenario steps --video out.gif
    python -m climb_env compare-plan --scenario steps --plot compare.png
    python -m climb_env margin --out runs/margin        # the margin study on the terrain suite
    python -m climb_env robustness --out runs/robustness  # randomised expert, random agent in the filter

``demo`` plays the expert (the plan's forces made safe at the measured stance) and writes a GIF;
``compare-plan`` plays it and compares the simulated torques, friction use and normal forces
with the plan's (the paper's Fig. 5); ``margin`` runs the expert over the terrain suite and a
friction grid and reports how much of the planned safety factor survives execution;
``robustness`` runs seeded episodes of the built-ins (the expert under randomisation, a random
agent inside the safety filter). The work is done in :mod:`climb_env.studies`.
"""

from __future__ import annotations

import argparse
import sys

from climb_env.settings_option import add_settings_argument, settings_from
from climb_env.studies.robustness import AGENTS as ROBUST_AGENTS
from planner import add_backend_arguments, backend_from, scenarios


def make_plans(args: argparse.Namespace) -> int:
    from climb_env.plan_store import PLAN_DIR, make_plans

    plans = make_plans(args.scenario or None)
    for name, plan in plans.items():
        print(f"{name}: {plan.rounds} rounds, {plan.n_instants} instants, "
              f"posture {plan.statistics.posture_time:.1f} s -> {PLAN_DIR / (name + '.json')}")
    return 0


def _make_env(args: argparse.Namespace, render_mode: str | None = None):
    from climb_env import TwoWallClimbEnv

    return TwoWallClimbEnv(args.scenario, mu=args.mu, render_mode=render_mode, **settings_from(args))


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


def margin(args: argparse.Namespace) -> int:
    from pathlib import Path

    from climb_env.studies.margin import margin_study
    from planner import ForceSettings, terrain_suite
    from planner.feasibility import parse_range

    settings = settings_from(args)
    suite = terrain_suite(args.seed, args.per_family)
    if args.families:
        wanted = set(args.families.split(","))
        suite = tuple(e for e in suite if e.family in wanted)
    if args.terrains:
        wanted = set(args.terrains.split(","))
        suite = tuple(e for e in suite if e.name in wanted)
    if not suite:
        raise SystemExit("no terrain of the suite matches --families / --terrains")
    out = Path(args.out)
    study = margin_study(suite, parse_range(args.mus), ForceSettings(s_mu=args.s_mu), settings=settings,
                         plan_dir=out / "plans", climb_dir=out / "climbs",
                         backend=backend_from(args))
    out.mkdir(parents=True, exist_ok=True)
    study.save(out / "margin.json")
    table = study.table()
    (out / "margin.md").write_text(f"# Margin study\n\nsettings: {settings or 'defaults'}\n\n{table}\n")
    study.plot(out / "margin.png")
    print(table)
    print(f"written: {out / 'margin.md'}, {out / 'margin.png'}, {out / 'margin.json'}")
    return 0


def _realisation_error(text: str) -> float | str:
    """``--realisation-error``: 'none', 'measured', 'transient' or a force [N]."""
    from climb_env.safety_filter import REALISATION_MODES

    if text in ("none", *REALISATION_MODES):
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'none', 'measured', 'transient' or a force in N, "
                                         f"got {text!r}") from None


def robustness(args: argparse.Namespace) -> int:
    from climb_env.studies.robustness import DEFAULT_AGENTS, robustness_study

    options = {name: value for name, value in (("max_force_change", args.max_force_change),
                                               ("loaded_min_normal_force", args.loaded_min_normal_force),
                                               ("realisation_error", args.realisation_error),
                                               ("realised_s_mu", args.realised_s_mu))
               if value is not None}
    if options.get("realisation_error") == "none":
        options["realisation_error"] = None
    env_options = settings_from(args, replan=args.replan)
    agents = args.agent or DEFAULT_AGENTS
    study = robustness_study(args.scenario or sorted(scenarios.BUILT_IN), args.seeds, agents,
                             args.s_mu, backend=backend_from(args), filter_options=options,
                             env_options=env_options)
    folder = study.save(args.out)
    table = study.table()
    print(table)
    print(f"written: {folder / 'robustness.md'}, {folder / 'robustness.json'}")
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
        add_settings_argument(p, "known_servo_gains=true")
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
    text = ("plan every terrain of the suite at every mu of a grid and climb it with the expert: does "
            "the planned S_mu survive execution")
    p_margin = sub.add_parser("margin", help=text, description=text)
    p_margin.add_argument("--seed", type=int, default=20261215, help="the terrain suite's seed")
    p_margin.add_argument("--per-family", type=int, default=5, help="terrains per family (the last held out)")
    p_margin.add_argument("--families", help="only these families, comma-separated (steps,gap,angled,...)")
    p_margin.add_argument("--terrains", help="only these terrains, comma-separated (steps-1,gap-3,...)")
    p_margin.add_argument("--mus", default="0.3,0.4,0.5,0.6,0.7,0.8,1.0,1.2",
                          help="friction grid, a,b,c or start:stop:step")
    p_margin.add_argument("--s-mu", type=float, default=1.8, help="S_mu the plans are made with")
    add_settings_argument(p_margin, "measured_footholds=false")
    add_backend_arguments(p_margin)
    p_margin.add_argument("--out", default="runs/margin",
                          help="output folder (plans are cached in OUT/plans, finished climbs in "
                               "OUT/climbs: a cut-off study resumes)")
    p_margin.set_defaults(run=margin)
    text = ("seeded episodes of the built-in scenarios: the expert under wide randomisation (knowing the "
            "drawn mu, payload and servo gains, or only the nominal ones), a random agent inside the "
            "safety filter")
    p_robust = sub.add_parser("robustness", help=text, description=text)
    p_robust.add_argument("--scenario", action="append", choices=sorted(scenarios.BUILT_IN),
                          help="only this scenario (repeatable); default: all")
    p_robust.add_argument("--agent", action="append",
                          choices=list(ROBUST_AGENTS),
                          help="only this agent (repeatable); default: the first three (the expert "
                               "knowing the drawn parameters, only the nominal ones, the random agent "
                               "in the filter); estimated-expert weighs its payload from the measured "
                               "contact forces, payload-expert is told it")
    p_robust.add_argument("--seeds", type=int, default=20,
                          help="episodes per scenario and agent (seeds 0..N-1)")
    p_robust.add_argument("--s-mu", type=float, default=1.8, help="the safety filter's S_mu")
    p_robust.add_argument("--max-force-change", type=float, default=None,
                          help="the safety filter's rate bound [N per force component and step] "
                               "(default: the filter's; inf: none)")
    p_robust.add_argument("--loaded-min-normal-force", type=float, default=None,
                          help="the safety filter's floor on every stance toe's normal force where that "
                               "is safe [N] (default: the environment's expert_min_normal_force; 0: only "
                               "the plain 2 N floor)")
    p_robust.add_argument("--realisation-error", type=_realisation_error, default=None,
                          help="the safety filter's realisation margin: 'none', a radius [N], 'measured' "
                               "(the largest realisation error of the last second) or 'transient' "
                               "(its largest change from one step to the next); default: none")
    p_robust.add_argument("--realised-s-mu", type=float, default=None,
                          help="the S_mu every force within that radius of the command keeps (default: "
                               "the filter's, 1.3)")
    p_robust.add_argument("--replan", choices=["round"], default=None,
                          help="re-plan the remaining rounds at every round boundary (the environment's "
                               "replan keyword; default: the fixed plan)")
    add_settings_argument(p_robust, "known_servo_gains=true")
    add_backend_arguments(p_robust)
    p_robust.add_argument("--out", default="runs/robustness", help="output folder")
    p_robust.set_defaults(run=robustness)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
