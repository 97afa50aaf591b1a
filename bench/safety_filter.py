"""Safety filter overhead per environment step against the bare environment step, in one run.

    python bench/safety_filter.py [--scenario steps] [--steps 600] [--solvers clarabel,generated]

Runs the same seeded episode bare (the expert's action straight into the env), and through the
SafetyFilter with each solver and three kinds of proposals: the expert's (on the edge of the
S_mu = 1.8 cone, so float32 rounding often sends them through the SOCP rather than the cheap
equilibrium projection), the expert's plus noise (outside the safe set: the SOCP runs), both at
the stance the expert has read already, and uniform random ones (the filter reads the stance).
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
from planner import PROJECTION_SOLVERS


def run(scenario: str, steps: int, noise: float | None, seed: int = 0, solver: str = "clarabel",
        proposals: str = "expert") -> dict:
    env = gym.make("TwoWallClimb-v0", scenario=scenario)
    wrapped = SafetyFilter(env, solver=solver) if noise is not None else env
    rng = np.random.default_rng(seed)
    base = env.unwrapped
    wrapped.reset(seed=seed)
    step_times, filter_times, infeasible = [], [], 0
    for _ in range(steps):
        action = base.expert_action() if proposals == "expert" else rng.uniform(-1, 1, 18).astype(np.float32)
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
    parser.add_argument("--solvers", default=",".join(PROJECTION_SOLVERS),
                        help="the projection's solvers to time, comma-separated (of "
                             f"{', '.join(PROJECTION_SOLVERS)})")
    args = parser.parse_args()
    solvers = [name for name in args.solvers.split(",") if name]
    unknown = sorted(set(solvers) - set(PROJECTION_SOLVERS))
    if unknown:
        parser.error(f"--solvers: unknown {unknown}; choose from {', '.join(PROJECTION_SOLVERS)}")
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    bare = run(args.scenario, args.steps, None)
    print(f"scenario {args.scenario}, {args.steps} steps per run (medians)")
    print(f"bare env.step (expert action):           {1e3 * bare['step']:.3f} ms")
    # the expert's proposals share the stance the expert read; random ones make the filter read it
    cases = (("expert's proposals", 0.0, "expert"), (f"expert + noise {args.noise}", args.noise, "expert"),
             ("random proposals", 0.0, "random"))
    worst = {}
    for solver in solvers:
        for label, noise, proposals in cases:
            result = run(args.scenario, args.steps, noise, solver=solver, proposals=proposals)
            # against the bare run's step, and against this run's own env.step (the same physics,
            # timed in alternation with the filter: the host's drift between runs cancels)
            ratio, own = result["filter"] / bare["step"], result["filter"] / result["step"]
            worst[solver] = max(worst.get(solver, 0.0), ratio, own)
            print(f"filter ({solver}), {label + ':':<27} {1e3 * result['filter']:.3f} ms "
                  f"(mean {1e3 * result['filter_mean']:.3f}) = {100 * ratio:.0f} % of a bare step, "
                  f"{100 * own:.0f} % of this run's env.step ({1e3 * result['step']:.3f} ms); "
                  f"infeasible {result['infeasible']}")
    print(f"load average after the run: {os.getloadavg()[0]:.2f}")
    for solver, ratio in worst.items():
        print(f"target: <= 15 % of a bare step ({solver}): {'met' if ratio <= 0.15 else 'NOT met'} "
              f"(the slowest case {100 * ratio:.0f} %, the larger of the two ratios)")

if __name__ == "__main__":
    main()
