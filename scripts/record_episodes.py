#!/usr/bin/env python
"""Record the expert's episodes on the built-in scenarios, or compare them with a recording.

A refactoring that claims "behaviour unchanged" records before the change and compares after::

    python scripts/record_episodes.py record --out /tmp/before      # on the old code
    python scripts/record_episodes.py compare --against /tmp/before  # on the new code

Each scenario runs in a fresh process (a fresh PyBullet world), seed 0, the expert acting, to the
end of the episode. Per step it keeps the observation, the action, the reward, the flags and every
numeric ``info`` entry. ``compare`` reports, per scenario and per quantity, whether the arrays are
identical and the largest absolute difference when they are not; it exits 1 on any difference.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
from pathlib import Path

import numpy as np

SCENARIOS = ("parallel", "steps", "angled", "obstacle")


def record_episode(scenario: str) -> dict[str, np.ndarray]:
    """The expert's episode on ``scenario`` (seed 0) as arrays, one row per step."""
    import gymnasium as gym

    import climb_env  # noqa: F401 -- registers TwoWallClimb-v0

    env = gym.make("TwoWallClimb-v0", scenario=scenario)
    observation, info = env.reset(seed=0)
    rows: dict[str, list] = {"observation": [observation], "action": [], "reward": [], "terminated": [],
                             "truncated": []}
    done = False
    while not done:
        action = env.unwrapped.expert_action()
        observation, reward, terminated, truncated, info = env.step(action)
        rows["observation"].append(observation)
        rows["action"].append(action)
        rows["reward"].append(reward)
        rows["terminated"].append(terminated)
        rows["truncated"].append(truncated)
        for key, value in info.items():
            if isinstance(value, (bool, int, float, np.floating, np.integer)):
                rows.setdefault(f"info_{key}", []).append(float(value))
        done = terminated or truncated
    env.close()
    return {key: np.asarray(value) for key, value in rows.items()}


def _record_to(args: tuple[str, str]) -> str:
    scenario, folder = args
    np.savez_compressed(Path(folder) / f"{scenario}.npz", **record_episode(scenario))
    return scenario


def _recorded(args: tuple[str]) -> dict[str, np.ndarray]:
    return record_episode(args[0])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_record = sub.add_parser("record", help="record the episodes into a folder of .npz files")
    p_record.add_argument("--out", type=Path, required=True, help="folder to write <scenario>.npz into")
    p_compare = sub.add_parser("compare", help="record again and compare with a recording")
    p_compare.add_argument("--against", type=Path, required=True, help="folder written by `record`")
    for p in (p_record, p_compare):
        p.add_argument("--scenario", action="append", choices=SCENARIOS, help="only this one (repeatable)")
        p.add_argument("--processes", type=int, default=2, help="scenarios run in parallel")
    args = parser.parse_args(argv)
    scenarios = args.scenario or list(SCENARIOS)
    context = multiprocessing.get_context("spawn")  # a fresh interpreter (and PyBullet) per episode
    if args.command == "record":
        args.out.mkdir(parents=True, exist_ok=True)
        with context.Pool(args.processes, maxtasksperchild=1) as pool:
            for name in pool.imap_unordered(_record_to, [(s, str(args.out)) for s in scenarios]):
                print(f"recorded {name} -> {args.out / (name + '.npz')}")
        return 0
    differs = False
    with context.Pool(args.processes, maxtasksperchild=1) as pool:
        episodes = pool.map(_recorded, [(s,) for s in scenarios])
    for name, now in zip(scenarios, episodes):
        with np.load(args.against / f"{name}.npz") as data:
            before = {key: data[key] for key in data.files}
        lines = []
        for key in sorted(set(before) | set(now)):
            if key not in before or key not in now:
                lines.append(f"  {key}: only in the {'new' if key in now else 'old'} recording")
                differs = True
                continue
            a, b = before[key], now[key]
            if a.shape != b.shape:
                lines.append(f"  {key}: shape {a.shape} before, {b.shape} now")
                differs = True
            elif not np.array_equal(a, b, equal_nan=True):
                diff = np.nanmax(np.abs(a.astype(float) - b.astype(float)))
                lines.append(f"  {key}: differs, largest |difference| {diff:.3e}")
                differs = True
        steps = len(now["reward"])
        print(f"{name}: {steps} steps, " + ("identical" if not lines else "DIFFERENT"))
        for line in lines:
            print(line)
    return 1 if differs else 0


if __name__ == "__main__":
    sys.exit(main())
