#!/usr/bin/env python
"""Train and compare agents on TwoWallClimb-v0: the planner, behaviour cloning, DAgger, PPO and SAC.

With no arguments: a short end-to-end demo on the default scenario (the shipped plan, expert
demonstrations, behaviour cloning, then the planner and BC evaluated on the same 20 seeded,
randomised episodes of the plan's first two rounds with and without the safety filter), printing
the comparison table with 95 % intervals.

Subcommands (``python train.py <command> --help`` lists each one's options):

  demo      the end-to-end demo above
  collect   record expert demonstrations into an .npz file
  bc        behaviour cloning on demonstrations (a PPO policy, saved as a PPO model)
  dagger    DAgger from demonstrations (the expert relabels the learner's states)
  train     PPO or SAC, with or without the safety filter, n_envs in parallel
  evaluate  one agent (planner, random, or a saved model) on seeded episodes
  compare   several agents on the same seeded episodes: a markdown table and a plot
  sweep     PPO or SAC trained once per point of a grid of seeds and settings (local processes
            or Ray Tune: --backend ray)

Any option can also come from a YAML file (``--config run.yaml``): its keys are the option names
(``timesteps: 20000``, ``safety_filter: true``, ``n_envs: 2``); options given on the command line win.
Results go into ``--run-dir`` (models, checkpoints, tensorboard logs, comparison.md/png).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

import yaml

COMMANDS = ("demo", "collect", "bc", "dagger", "train", "evaluate", "compare", "sweep")


def _setting(text: str) -> tuple[str, object]:
    from climb_env.settings_option import parse_setting  # here: importing climb_env takes seconds

    return parse_setting(text)


def _settings(args: argparse.Namespace) -> dict:
    from climb_env.settings_option import settings_from

    return settings_from(args)


def _env_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("environment")
    group.add_argument("--scenario", default="steps",
                       help="built-in scenario: steps, parallel, obstacle, angled (default: steps)")
    group.add_argument("--mu", type=float, default=None,
                       help="friction coefficient (default: the scenario's)")
    group.add_argument("--randomize", action=argparse.BooleanOptionalAction, default=False,
                       help="randomise mu, payload, servo stiffness and wall gap per episode")
    group.add_argument("--max-episode-steps", type=int, default=None,
                       help="time limit per episode (default: the environment's)")
    group.add_argument("--rounds", type=int, default=None,
                       help="climb only the plan's first ROUNDS rounds (a short horizon; default: all)")
    group.add_argument("--s-mu", type=float, default=1.8, help="the safety filter's friction factor S_mu")
    group.add_argument("--s-tau", type=float, default=1.0, help="the safety filter's torque factor S_tau")
    group.add_argument("--set", type=_setting, action="append", metavar="KEY=VALUE",
                       help="a climb_env.EnvSettings field for every environment, --preset's too "
                            "(repeatable), e.g. expert_realisation_margin=0")
    parser.add_argument("--seed", type=int, default=0, help="seed of training and of the evaluation episodes")
    parser.add_argument("--config", type=Path, default=None, help="YAML file with option values")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="progress bars")


def _bc_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("behaviour cloning")
    group.add_argument("--epochs", type=int, default=30, help="passes over the demonstrations")
    group.add_argument("--batch-size", type=int, default=256, help="samples per gradient step")
    group.add_argument("--lr", type=float, default=1e-3, help="learning rate")


def _demo_options(parser: argparse.ArgumentParser, episodes: int) -> None:
    group = parser.add_argument_group("demonstrations")
    group.add_argument("--demos", type=Path, default=None, help="an .npz file of demonstrations to use")
    group.add_argument("--demo-episodes", type=int, default=episodes,
                       help="expert episodes to record when --demos is not given")
    group.add_argument("--noise", type=float, default=0.01,
                       help="std of the noise on the executed expert action while recording [action units]")


def _eval_options(parser: argparse.ArgumentParser, episodes: int,
                  processes: str = "the episodes run one after the other in this process") -> None:
    from planner import add_backend_arguments

    group = parser.add_argument_group("evaluation")
    group.add_argument("--episodes", type=int, default=episodes, help="evaluation episodes per agent")
    group.add_argument("--filter", choices=("off", "on", "both"), default="both",
                       help="evaluate without, with, or both without and with the safety filter")
    add_backend_arguments(group, processes_default=processes)


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", metavar="command")
    sub: dict[str, argparse.ArgumentParser] = {}

    def add(name: str, help_: str, run_dir: str) -> argparse.ArgumentParser:
        command = commands.add_parser(name, help=help_, description=help_)
        _env_options(command)
        command.add_argument("--run-dir", type=Path, default=Path(run_dir), help="output folder")
        sub[name] = command
        return command

    demo = add("demo", "end-to-end demo: plan, demonstrations, BC, comparison with the planner", "runs/demo")
    _demo_options(demo, 6)
    _bc_options(demo)
    _eval_options(demo, 20, processes="all cores")
    # Seeded episodes that differ (randomised), enough of them for intervals, on a two-round horizon
    # so that the demo stays a few minutes long.
    demo.set_defaults(randomize=True, rounds=2, processes=os.cpu_count() or 1)

    collect = add("collect", "record expert demonstrations (.npz)", "runs/demos")
    collect.add_argument("--demo-episodes", type=int, default=10, help="expert episodes")
    collect.add_argument("--noise", type=float, default=0.01, help="std of the noise on the executed action")
    collect.add_argument("--out", type=Path, default=None, help="output file (default: RUN_DIR/demos.npz)")

    bc = add("bc", "behaviour cloning on expert demonstrations", "runs/bc")
    _demo_options(bc, 10)
    _bc_options(bc)

    dagger = add("dagger", "DAgger: the expert relabels the learner's states", "runs/dagger")
    _demo_options(dagger, 5)
    _bc_options(dagger)
    group = dagger.add_argument_group("DAgger")
    group.add_argument("--iterations", type=int, default=3, help="rounds of learner rollouts")
    group.add_argument("--episodes-per-iteration", type=int, default=3, help="learner episodes per round")
    group.add_argument("--beta", type=float, default=0.5, help="probability the expert acts in round 1")

    train = add("train", "train PPO or SAC", "runs/train")
    _rl_options(train)

    sweep = add("sweep", "train PPO or SAC once per point of a grid of seeds and settings", "runs/sweep")
    _rl_options(sweep)
    group = sweep.add_argument_group("sweep")
    group.add_argument("--seeds", default="0,1,2", help="training seeds, comma-separated")
    group.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2",
                       help="another grid axis (repeatable): an RLConfig field (learning_rate=3e-4,1e-3) or "
                            "env. and an EnvConfig field (env.safety_filter=false,true)")
    from planner import add_backend_arguments

    add_backend_arguments(group, processes_default="all cores; Ray Tune gives each trial --n-envs CPUs")

    evaluate = add("evaluate", "evaluate one agent on seeded episodes", "runs/evaluate")
    evaluate.add_argument("--agent", default="planner",
                          help="'planner', 'random', or the path of a saved model (.zip)")
    _eval_options(evaluate, 5)

    compare = add("compare", "compare agents on the same seeded episodes", "runs/compare")
    compare.add_argument("--agents", nargs="+", default=["planner"],
                         help="'planner', 'random', PATH or NAME=PATH (e.g. planner bc=runs/bc/model.zip)")
    compare.add_argument("--preset", default=None,
                         help="a named comparison of agents.PRESETS (e.g. 'randomized'; a name it "
                              "lacks lists them): train and compare its rows instead (its world, "
                              "budgets and rows; --agents, the environment options and --episodes "
                              "do not apply)")
    _eval_options(compare, 5)
    return parser, sub


def _rl_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("RL")
    group.add_argument("--algorithm", choices=("ppo", "sac"), default="ppo")
    group.add_argument("--timesteps", type=int, default=10_000, help="environment steps")
    group.add_argument("--safety-filter", action=argparse.BooleanOptionalAction, default=False,
                       help="train inside the safety filter")
    group.add_argument("--n-envs", type=int, default=1, help="parallel environments (SubprocVecEnv above 1)")
    group.add_argument("--init-from", type=Path, default=None, help="start PPO from a saved BC/DAgger model")
    group.add_argument("--lr", type=float, default=None, help="learning rate (default: the algorithm's)")
    group.add_argument("--n-steps", type=int, default=512, help="PPO rollout length per environment")
    group.add_argument("--batch-size", type=int, default=64, help="minibatch size")
    group.add_argument("--checkpoint-every", type=int, default=5_000,
                       help="steps between checkpoints (0: none)")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parse the command line; with no command, the demo. YAML values become defaults, flags override them."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS and argv[0] not in ("-h", "--help"):
        argv = ["demo", *argv]
    parser, sub = build_parser()
    args = parser.parse_args(argv)
    if args.config is not None:
        values = yaml.safe_load(args.config.read_text()) or {}
        if not isinstance(values, dict):
            parser.error(f"{args.config}: expected a mapping of option names to values")
        values = {str(key).replace("-", "_"): value for key, value in values.items()}
        known = vars(args)
        unknown = sorted(set(values) - set(known))
        if unknown:
            parser.error(f"{args.config}: unknown options for '{args.command}': {', '.join(unknown)}")
        paths = {key for key, value in known.items() if isinstance(value, Path)}
        for key in values:
            if key in paths and values[key] is not None:
                values[key] = Path(values[key])
        sub[args.command].set_defaults(**values)
        args = parser.parse_args(argv)
    return args


# ----------------------------------------------------------------------------------------------------------
# the commands


def _env_config(args: argparse.Namespace, safety_filter: bool = False):
    from agents import EnvConfig

    return EnvConfig(scenario=args.scenario, mu=args.mu, randomize=args.randomize,
                     safety_filter=safety_filter,
                     s_mu=args.s_mu, s_tau=args.s_tau, max_episode_steps=args.max_episode_steps,
                     rounds=args.rounds, settings=_settings(args))


def _bc_config(args: argparse.Namespace):
    from agents import BCConfig

    return BCConfig(epochs=args.epochs, batch_size=args.batch_size, learning_rate=args.lr, seed=args.seed)


def _demonstrations(args: argparse.Namespace, env):
    """Load ``--demos`` or record ``--demo-episodes`` expert episodes (saved into the run folder)."""
    from agents import Demonstrations, record

    if args.demos is not None:
        demos = Demonstrations.load(args.demos)
        print(f"loaded {len(demos)} samples from {demos.n_episodes} episodes ({args.demos})")
        return demos
    # Reset seeds from 1000 on: the evaluation's episodes (seed, seed + 1, ...) are not in the data.
    demos = record(env, args.demo_episodes, seed=1000 + args.seed, noise=args.noise, progress=args.progress,
                   scenario=args.scenario)
    path = demos.save(args.run_dir / "demos.npz")
    print(f"recorded {len(demos)} samples from {demos.n_episodes} expert episodes "
          f"({demos.episode_successes.mean():.0%} successful) -> {path}")
    return demos


def _filters(choice: str) -> list[bool]:
    return {"off": [False], "on": [True], "both": [False, True]}[choice]


def _agent(spec: str, seed: int):
    """'planner', 'random', PATH or NAME=PATH -> an agent."""
    from agents import ModelAgent, PlannerAgent, RandomAgent

    name, _, path = spec.rpartition("=")
    if path == "planner":
        agent = PlannerAgent()
    elif path == "random":
        agent = RandomAgent(seed=seed)
    else:
        agent = ModelAgent.load(path)
    if name:
        agent.name = name
    return agent


def _evaluation_backend(args: argparse.Namespace):
    """Where evaluation episodes run: in this process unless --backend or --processes asks for workers."""
    from planner import backend_from

    return backend_from(args) if args.backend == "ray" or args.processes else None


def _compare(agents: list, args: argparse.Namespace, title: str) -> str:
    from agents import evaluate, write_report

    backend = _evaluation_backend(args)
    results = [evaluate(agent, args.scenario, args.episodes, args.seed, filter=on,
                        env_config=_env_config(args), progress=args.progress, backend=backend)
               for agent in agents for on in _filters(args.filter)]
    report = write_report(results, args.run_dir, title=title)
    table = report.read_text()
    print(table)
    print(f"written: {report}, {args.run_dir / 'comparison.png'}, {args.run_dir / 'episodes.json'}")
    return table


def run_demo(args: argparse.Namespace) -> None:
    from agents import ModelAgent, PlannerAgent, make_env, train_bc

    args.run_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(_env_config(args))
    try:
        plan = env.unwrapped.plan
        print(f"[1/4] plan for scenario '{args.scenario}' (shipped with the package):")
        if hasattr(plan, "statistics_table"):
            print(plan.statistics_table())
        print(f"[2/4] expert demonstrations (the plan made safe at the measured stance, noise {args.noise})")
        demos = _demonstrations(args, env)
        print(f"[3/4] behaviour cloning: {args.epochs} epochs")
        model, losses = train_bc(env, demos, _bc_config(args), progress=args.progress)
        print(f"      loss {losses[0]:.4f} -> {losses[-1]:.4f}")
        path = ModelAgent(model).save(args.run_dir / "bc.zip")
    finally:
        env.close()
    print(f"      saved {path}")
    world = "randomised" if args.randomize else "nominal"
    print(f"[4/4] evaluation: {args.episodes} seeded {world} episodes per agent, filter {args.filter}")
    planner = PlannerAgent()
    planner.name = "planner (nominal)"  # it knows the nominal mu and no payload, whatever was drawn
    horizon = f"first {args.rounds} rounds" if args.rounds else "whole plan"
    _compare([planner, ModelAgent(model, "bc")], args,
             f"Demo: planner vs behaviour cloning on '{args.scenario}' ({horizon}, {world} episodes; "
             f"{demos.n_episodes} expert episodes, {args.epochs} BC epochs)")


def run_collect(args: argparse.Namespace) -> None:
    from agents import make_env, record

    env = make_env(_env_config(args))
    try:
        demos = record(env, args.demo_episodes, seed=1000 + args.seed, noise=args.noise,
                       progress=args.progress, scenario=args.scenario)
    finally:
        env.close()
    path = demos.save(args.out or args.run_dir / "demos.npz")
    print(f"{len(demos)} samples from {demos.n_episodes} episodes "
          f"({demos.episode_successes.mean():.0%} successful) -> {path}")


def run_bc(args: argparse.Namespace) -> None:
    from agents import ModelAgent, make_env, train_bc

    args.run_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(_env_config(args))
    try:
        demos = _demonstrations(args, env)
        model, losses = train_bc(env, demos, _bc_config(args), progress=args.progress)
    finally:
        env.close()
    path = ModelAgent(model).save(args.run_dir / "model.zip")
    print(f"BC loss {losses[0]:.4f} -> {losses[-1]:.4f}; saved {path}")


def run_dagger(args: argparse.Namespace) -> None:
    from agents import DAggerConfig, ModelAgent, make_env, train_dagger

    args.run_dir.mkdir(parents=True, exist_ok=True)
    config = DAggerConfig(iterations=args.iterations, episodes_per_iteration=args.episodes_per_iteration,
                          beta=args.beta, bc=_bc_config(args))
    env = make_env(_env_config(args))
    try:
        demos = _demonstrations(args, env)
        model, data = train_dagger(env, demos, config, seed=args.seed, progress=args.progress)
    finally:
        env.close()
    data.save(args.run_dir / "dagger_data.npz")
    path = ModelAgent(model).save(args.run_dir / "model.zip")
    print(f"DAgger: {len(data)} samples after {config.iterations} iterations; saved {path}")


def _rl_config(args: argparse.Namespace):
    from agents import RLConfig

    return RLConfig(algorithm=args.algorithm, env=_env_config(args, args.safety_filter),
                    total_timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs,
                    run_dir=str(args.run_dir), checkpoint_every=args.checkpoint_every,
                    init_from=str(args.init_from) if args.init_from else None, learning_rate=args.lr,
                    n_steps=args.n_steps, batch_size=args.batch_size, progress_bar=args.progress)


def run_train(args: argparse.Namespace) -> None:
    from agents import train_rl

    result = train_rl(_rl_config(args))
    safety = result.safety
    print(f"{args.algorithm.upper()}{' + filter' if args.safety_filter else ''}: {safety['steps']} steps, "
          f"{safety['episodes']} episodes, {safety['falls']} falls, {safety['successes']} successes, "
          f"{safety['cost_steps']} steps with cost during training; saved {result.model_path}")
    print(f"tensorboard --logdir {args.run_dir / 'tensorboard'}")


def run_sweep(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from agents import sweep, sweep_table
    from planner import backend_from

    grid: dict[str, list] = {"seed": [int(v) for v in args.seeds.split(",")]}
    for axis in args.vary:
        key, sep, values = axis.partition("=")
        if not sep or not values:
            raise SystemExit(f"--vary {axis!r}: expected KEY=V1,V2 (e.g. learning_rate=3e-4,1e-3)")
        grid[key.replace("-", "_")] = [yaml.safe_load(v) for v in values.split(",")]
    rows = sweep(replace(_rl_config(args), progress_bar=False), grid, backend_from(args))
    print(sweep_table(rows))
    written = (args.run_dir / name for name in ("sweep.md", "sweep.json", "curves.png"))
    print(f"written: {', '.join(map(str, written))}")


def run_evaluate(args: argparse.Namespace) -> None:
    _compare([_agent(args.agent, args.seed)], args, f"Evaluation of {args.agent} on '{args.scenario}'")


def run_compare(args: argparse.Namespace) -> None:
    if args.preset is not None:
        from agents import PRESETS, run_comparison

        if args.preset not in PRESETS:
            raise SystemExit(f"--preset {args.preset!r}: choose one of {', '.join(sorted(PRESETS))}")
        preset = PRESETS[args.preset]
        if args.set:
            # on top of the preset's own settings, not instead of them
            preset = preset.replace(env=preset.env.replace(settings={**dict(preset.env.settings),
                                                                     **_settings(args)}))
        table = run_comparison(preset, args.run_dir, args.seed, _evaluation_backend(args), args.progress)
        print(table.read_text())
        print(f"written: {table}, {args.run_dir / 'comparison.png'}, {args.run_dir / 'preset.json'}")
        return
    _compare([_agent(spec, args.seed) for spec in args.agents], args, f"Comparison on '{args.scenario}'")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    import torch

    torch.set_num_threads(1)  # small networks: one thread each leaves the other core to the simulator
    {"demo": run_demo, "collect": run_collect, "bc": run_bc, "dagger": run_dagger, "train": run_train,
     "evaluate": run_evaluate, "compare": run_compare, "sweep": run_sweep}[args.command](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
