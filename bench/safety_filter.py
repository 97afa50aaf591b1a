"""Safety filter overhead per environment step against the bare environment step, in one run.

    python bench/safety_filter.py [--scenario steps] [--steps 600]

Runs the same seeded episode three times: bare (the expert's action straight into the env), and
through the SafetyFilter with two kinds of proposals: the expert's (on the edge of the S_mu = 1.8
cone, so float32 rounding often sends them through the SOCP rather than the cheap equilibrium
projection) and the expert's plus noise (outside the safe set: the SOCP runs).
The filter's cost is its own timer (stance readout + projection + conversion), the bare step is
``env.step``. Target: <= 15 % of a bare step (issue 5 asked 0.3 ms and 30 %).
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

from climb_env import SafetyFilter  # importing climb_env registers TwoWallClimb-v0


def run(scenario: str, steps: int, noise: float | None, seed: int = 0) -> dict:
    env = gym.make("TwoWallClimb-v0", scenario=scenario)
    wrapped = SafetyFilter(env) if noise is not None else env
    rng = np.random.default_rng(seed)
    base = env.unwrapped
    wrapped.reset(seed=seed)
    step_times, filter_times, infeasible = [], [], 0
    for _ in range(steps):
        action = base.expert_action()
        if noise:
            action = np.clip(action + rng.normal(scale=noise, size=18), -1, 1).astype(np.float32)
        if noise is not None:
            tic = time.perf_counter()
            safe = wrapped.action(action)
            filter_times.append(time.perf_counter() - tic)
            report = wrapped.last_report
            infeasible += not report["filter_feasible"]
            action = safe
        tic = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        step_times.append(time.perf_counter() - tic)
        if terminated or truncated:
            wrapped.reset(seed=seed)
    env.close()
    return {"step": np.median(step_times), "filter": np.median(filter_times) if filter_times else 0.0,
            "filter_mean": np.mean(filter_times) if filter_times else 0.0, "infeasible": infeasible}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="steps")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--noise", type=float, default=0.2, help="std of the noise on the unsafe proposals")
    args = parser.parse_args()
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    bare = run(args.scenario, args.steps, None)
    print(f"scenario {args.scenario}, {args.steps} steps per run (medians)")
    print(f"bare env.step (expert action):           {1e3 * bare['step']:.3f} ms")
    cases = (("expert's proposals", 0.0), (f"expert + noise {args.noise}", args.noise))
    ratios = []
    for label, noise in cases:
        result = run(args.scenario, args.steps, noise)
        ratio = result["filter"] / bare["step"]
        ratios.append(ratio)
        print(f"filter, {label + ':':<33} {1e3 * result['filter']:.3f} ms "
              f"(mean {1e3 * result['filter_mean']:.3f}) = {100 * ratio:.0f} % of a bare step; "
              f"env.step {1e3 * result['step']:.3f} ms; infeasible {result['infeasible']}")
    print(f"load average after the run: {os.getloadavg()[0]:.2f}")
    worst = max(ratios)
    print(f"target: <= 15 % of a bare step: {'met' if worst <= 0.15 else 'NOT met'} "
          f"(the slower case {100 * worst:.0f} %)")


if __name__ == "__main__":
    main()
