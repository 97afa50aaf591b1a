"""Benchmark the (alpha, mu) feasibility study: grid points per second, serial against all cores,
and (``--ray``) on a local Ray of as many CPUs.

The runs label the same grid in one process run, so their ratios are the speed-ups on this machine
(timed back to back, on a machine shared with other work: the load average is printed). Ray is
started and its workers warmed up before the timing, as a cluster is up before a job reaches it;
its row's ratio against the local processes is the backend's overhead.

    python bench/feasibility.py [--alpha 0:40:2] [--mu 0.2:1.5:0.05] [--ray]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from planner import Backend, feasibility_grid, start_ray
from planner.feasibility import parse_range


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--alpha", default="0:40:2", help="wall angles [deg]")
    parser.add_argument("--mu", default="0.2:1.5:0.05", help="friction coefficients")
    parser.add_argument("--rounds", type=int, default=2, help="rounds per point")
    parser.add_argument("--ray", action="store_true", help="also on a local Ray (pip install -e '.[ray]')")
    args = parser.parse_args()
    alphas, mus = parse_range(args.alpha), parse_range(args.mu)
    points = len(alphas) * len(mus)
    cores = os.cpu_count() or 1
    runs = {"serial": Backend(processes=1), f"{cores} processes": Backend(processes=cores)}
    if args.ray:
        ray = runs[f"Ray, {cores} CPUs"] = Backend("ray", cores)
        start_ray(ray)
        # warm every worker: its first task imports cvxpy and SCIP
        feasibility_grid(alphas[:cores], mus[:1], rounds=1, backend=ray, progress=False)
    print(f"load average before the runs: {os.getloadavg()[0]:.2f} on {cores} cores")
    timings = {}
    grids = {}
    for label, backend in runs.items():
        start = time.perf_counter()
        grids[label] = feasibility_grid(alphas, mus, rounds=args.rounds, backend=backend, progress=False)
        timings[label] = time.perf_counter() - start
    labels = [g.labels for g in grids.values()]
    same = all(np.array_equal(labels[0], other) for other in labels[1:])
    serial = timings["serial"]
    print(f"{points} grid points ({len(alphas)} alphas x {len(mus)} mus, {args.rounds} rounds each)")
    print(f"{'run':>16}{'seconds':>10}{'points/s':>10}{'speed-up':>10}")
    for label, seconds in timings.items():
        print(f"{label:>16}{seconds:>10.2f}{points / seconds:>10.1f}{serial / seconds:>9.2f}x")
    print(f"same labels in every run: {same}")
    if args.ray:
        ratio = timings[f"Ray, {cores} CPUs"] / timings[f"{cores} processes"]
        print(f"Ray against local processes: {ratio:.2f}x the time (target <= 1.2x)")
    print(f"load average after the runs: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
