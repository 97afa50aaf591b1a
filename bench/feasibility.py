"""Benchmark the (alpha, mu) feasibility study: grid points per second, serial against all cores.

Both runs label the same grid in one process run, so their ratio is the parallel speed-up on this
machine (the two are timed back to back, on a machine shared with other work).

    python bench/feasibility.py [--alpha 0:40:2] [--mu 0.2:1.5:0.05]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from planner import feasibility_grid
from planner.feasibility import parse_range


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--alpha", default="0:40:2", help="wall angles [deg]")
    parser.add_argument("--mu", default="0.2:1.5:0.05", help="friction coefficients")
    parser.add_argument("--rounds", type=int, default=2, help="rounds per point")
    args = parser.parse_args()
    alphas, mus = parse_range(args.alpha), parse_range(args.mu)
    points = len(alphas) * len(mus)
    cores = os.cpu_count() or 1
    timings = {}
    grids = {}
    for label, processes in (("serial", 1), (f"{cores} processes", cores)):
        start = time.perf_counter()
        grids[label] = feasibility_grid(alphas, mus, rounds=args.rounds, processes=processes, progress=False)
        timings[label] = time.perf_counter() - start
    same = np.array_equal(*(g.labels for g in grids.values()))
    serial = timings["serial"]
    print(f"{points} grid points ({len(alphas)} alphas x {len(mus)} mus, {args.rounds} rounds each)")
    print(f"{'run':>14}{'seconds':>10}{'points/s':>10}{'speed-up':>10}")
    for label, seconds in timings.items():
        print(f"{label:>14}{seconds:>10.2f}{points / seconds:>10.1f}{serial / seconds:>9.2f}x")
    print(f"same labels in both runs: {same}")


if __name__ == "__main__":
    main()
