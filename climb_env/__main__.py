"""Command line of the environment.

    python -m climb_env make-plans                 # re-plan the built-in scenarios' shipped plans
    python -m climb_env demo --scenario steps --video out.gif
    python -m climb_env compare-plan --scenario steps --plot compare.png

``demo`` plays the expert (the force planner at the measured stance) and writes a GIF;
``compare-plan`` plays it and compares the simulated torques, friction use and normal forces
with the plan's (the paper's Fig. 5, planned against simulated).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from planner import scenarios


def make_plans(args: argparse.Namespace) -> int:
    from climb_env.plan_store import PLAN_DIR, make_plans

    plans = make_plans(args.scenario or None)
    for name, plan in plans.items():
        print(f"{name}: {plan.rounds} rounds, {plan.n_instants} instants, "
              f"posture {plan.stats['posture_time']:.1f} s -> {PLAN_DIR / (name + '.json')}")
    return 0


def _make_env(args: argparse.Namespace, render_mode: str | None = None):
    from climb_env.env import TwoWallClimbEnv

    return TwoWallClimbEnv(args.scenario, mu=args.mu, render_mode=render_mode)


def demo(args: argparse.Namespace) -> int:
    from PIL import Image

    env = _make_env(args, "rgb_array" if args.video else None)
    _, info = env.reset(seed=args.seed)
    frames, steps, done = [], 0, False
    while not done:
        if args.video and steps % args.every == 0:
            frames.append(Image.fromarray(env.render()))
        _, _, terminated, truncated, info = env.step(env.expert_action())
        done = terminated or truncated
        steps += 1
    env.close()
    print(f"{args.scenario}: {steps} steps ({steps * env.sim.control_dt:.1f} s simulated), "
          f"{info.get('termination_reason', 'time limit')}; largest loaded-toe slip "
          f"{1e3 * info['max_slip']:.1f} mm")
    if args.video:
        duration = int(round(1000 * args.every * env.sim.control_dt / args.speed))
        frames[0].save(args.video, save_all=True, append_images=frames[1:], duration=duration, loop=0)
        print(f"{len(frames)} frames written to {args.video}")
    return 0 if info["is_success"] else 1


def simulate_against_plan(env, seed: int = 0) -> dict:
    """Play the expert and record, per control step, each leg's largest |servo torque| [N m],
    mu_c of the loaded stance toes (NaN otherwise) and measured normal force [N], with the step's
    instant and its position on the plan's instant axis (instant k spans k - 0.5 .. k + 0.5)."""
    env.reset(seed=seed)
    controller = env.controller
    rows = {"time_index": [], "tau_c": [], "mu_c": [], "normal": [], "instant": [], "phase": []}
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(env.expert_action())
        done = terminated or truncated
        command = env.command
        segment = controller.segment_at(command.step)
        first = controller.instant_start(command.instant)
        last = max(s.start + s.steps for s in controller.segments if s.instant == command.instant
                   and s.phase != "settle")
        if segment.phase == "settle":
            continue
        contacts = env.sim.toe_contacts()
        normal = contacts.normal_magnitude
        loaded = command.in_stance & (normal >= env.settings.slip_load)
        mu_c = np.full(6, np.nan)
        mu_c[loaded] = np.linalg.norm(contacts.friction[loaded], axis=1) / normal[loaded]
        rows["time_index"].append(command.instant - 0.5 + (command.step - first + 1) / (last - first))
        rows["tau_c"].append(env.sim.peak_torques.max(axis=1))
        rows["mu_c"].append(mu_c)
        rows["normal"].append(np.where(command.in_stance, normal, np.nan))
        rows["instant"].append(command.instant)
        rows["phase"].append(command.phase)
    record = {k: np.array(v) for k, v in rows.items()}
    record["info"] = info
    return record


def agreement(plan, record: dict) -> dict:
    """Planned against simulated at the plan's instants: a lift instant is sampled in the middle of
    its ``move`` phase (leg in the air, body still), a push instant at its last step."""
    picks = []
    for k, kind in enumerate(plan.instant_kind):
        steps = np.flatnonzero((record["instant"] == k) & (record["phase"] == ("move" if kind == "lift"
                                                                               else "push")))
        if len(steps):
            picks.append((k, steps[len(steps) // 2] if kind == "lift" else steps[-1]))
    errors, mu_errors, tau_errors = [], [], []
    for k, row in picks:
        planned_normal = np.einsum("lj,lj->l", plan.forces[k], plan.normals[k])
        legs = plan.in_stance[k] & (planned_normal > 5.0)
        errors += list(np.abs(record["normal"][row, legs] - planned_normal[legs]) / planned_normal[legs])
        mu = record["mu_c"][row, legs]
        mu_errors += list(np.abs(mu[np.isfinite(mu)] - plan.mu_c_per_leg[k, legs][np.isfinite(mu)]))
        tau_errors += list(np.abs(record["tau_c"][row] - plan.tau_c_per_leg[k]))
    return {"instants": len(picks), "normal_median_relative_error": float(np.median(errors)),
            "normal_p90_relative_error": float(np.percentile(errors, 90)),
            "mu_c_median_abs_error": float(np.median(mu_errors)),
            "tau_c_median_abs_error": float(np.median(tau_errors)),
            "planned_max_tau_c": float(plan.tau_c_per_leg.max()),
            "simulated_max_tau_c": float(np.nanmax(record["tau_c"])),
            "planned_max_mu_c": float(plan.mu_c_per_leg.max()),
            "simulated_max_mu_c": float(np.nanmax(record["mu_c"]))}


def compare_plan(args: argparse.Namespace) -> int:
    env = _make_env(args)
    record = simulate_against_plan(env, args.seed)
    env.close()
    plan, info = env.plan, record["info"]
    result = agreement(plan, record)
    print(f"{args.scenario}: {plan.rounds} rounds, {plan.n_instants} instants; simulation: "
          f"{info.get('termination_reason', 'time limit')}")
    print(f"normal forces at {result['instants']} instants, simulated vs planned: median relative "
          f"error {100 * result['normal_median_relative_error']:.1f} % "
          f"(90th percentile {100 * result['normal_p90_relative_error']:.1f} %)")
    print(f"mu_c: median |sim - plan| {result['mu_c_median_abs_error']:.3f}; largest planned "
          f"{result['planned_max_mu_c']:.3f}, simulated {result['simulated_max_mu_c']:.3f} "
          f"(mu = {float(np.max(plan.mu)):.2f})")
    print(f"max joint torque per leg: median |sim - plan| {result['tau_c_median_abs_error']:.2f} N m; "
          f"largest planned {result['planned_max_tau_c']:.2f}, simulated {result['simulated_max_tau_c']:.2f} "
          f"N m (tau_max = {plan.params.tau_max:.0f} N m)")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from planner.plots import plot_safety_curves

        fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
        plot_safety_curves(plan, axes, simulated=record)
        axes[0].set_title(f"{args.scenario}: planned (solid) and simulated (dotted) per leg")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"plot written to {args.plot}")
    return 0 if info.get("is_success") else 1


def validate_feasibility(args: argparse.Namespace) -> int:
    from climb_env.studies.feasibility_check import summary, validate
    from planner.feasibility import FeasibilityGrid

    points = validate(FeasibilityGrid.load(args.grid), count=args.samples, seed=args.seed)
    print(summary(points))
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
