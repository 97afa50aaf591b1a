"""Benchmark the contact-force planner and the safety projection against naive cvxpy.

Prints, from one run: the median time per instant (data set-up included) and per projection of
the fast path (Clarabel's own API, problems built once and updated) and of a naive cvxpy
formulation rebuilt for every solve, their ratios, and the problem sizes next to the paper's
(61 variables, 108 constraints). ``--sweep`` also prints how S_tau and the total normal force
move with ``normal_weight`` on the nominal stance.

    python bench/force_planner.py [--stances 40] [--repeats 5] [--sweep]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from tqdm import tqdm

from planner import (
    ForcePlanner,
    ForceProjector,
    ForceSettings,
    Hexapod,
    Stance,
    nominal_stance,
    rotation_matrix,
)
from planner.force import ContactRows
from planner.force.reference import force_plan_reference, projection_reference

PAPER_VARIABLES, PAPER_CONSTRAINTS, PAPER_MS = 61, 108, 10.0


def stances(hexapod: Hexapod, count: int, rng: np.random.Generator) -> list[Stance]:
    """Nominal stances with the body moved and tilted a little; one in three lifts a leg."""
    base = nominal_stance(hexapod)
    result = []
    for k in range(count):
        mask = np.ones(6, dtype=bool)
        if k % 3 == 0:
            mask[k % 6] = False
        toes = base.toes + rng.uniform(-0.04, 0.04, (6, 3)) * [0, 1, 1]
        result.append(Stance.from_pose(hexapod, toes, base.normals, base.com + rng.uniform(-0.03, 0.03, 3),
                                       rotation_matrix(rng.uniform(-0.08, 0.08, 3)), in_stance=mask))
    return result


def fresh(stance: Stance) -> Stance:
    """A new stance of the same values: what a stance derives once (its matrices) is then part of
    the timed solve, as for the environment's new stance at every step."""
    return Stance.trusted(stance.toes, stance.normals, stance.joint_angles, stance.in_stance, stance.mu,
                          stance.com, stance.rotation_body_to_world, stance.payload, stance.acceleration)


def median_ms(function, items, repeats: int, label: str, prepare=lambda item: item) -> float:
    """Median time of ``function(prepare(item))`` over the items and repeats, ``prepare`` untimed."""
    times = []
    for _ in tqdm(range(repeats), desc=label, leave=False):
        for item in items:
            item = prepare(item)
            start = time.perf_counter()
            function(item)
            times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stances", type=int, default=40, help="number of random stances")
    parser.add_argument("--repeats", type=int, default=5, help="passes of the fast path over them")
    parser.add_argument("--sweep", action="store_true", help="also sweep normal_weight")
    args = parser.parse_args()
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

    hexapod = Hexapod()
    rng = np.random.default_rng(0)
    cases = stances(hexapod, args.stances, rng)
    planner = ForcePlanner(hexapod)
    projector = ForceProjector(hexapod)
    planned = [planner.solve(s) for s in cases]
    if not all(r.found for r in planned):
        raise SystemExit("some benchmark stances have no force plan: the benchmark needs feasible ones")
    # Proposals a learning agent might make: the plan plus noise, rarely safe as they are.
    proposals = [(s, r.forces + rng.normal(scale=30.0, size=(6, 3))) for s, r in zip(cases, planned)]

    fast_plan = median_ms(planner.solve, cases, args.repeats, "fast planner", fresh)
    naive_plan = median_ms(lambda s: force_plan_reference(hexapod, s, planner.settings), cases, 1,
                           "cvxpy planner")
    fast_proj = median_ms(lambda c: projector.project(*c), proposals, args.repeats, "fast projection",
                          lambda c: (fresh(c[0]), c[1]))
    naive_proj = median_ms(lambda c: projection_reference(hexapod, c[0], c[1], 1.8, 1.0, 2.0),
                           proposals, 1, "cvxpy projection")
    shortcut = sum(projector.project(*c).iterations == 0 for c in proposals)

    six = planner.solve(nominal_stance(hexapod))
    reference = force_plan_reference(hexapod, nominal_stance(hexapod), ForceSettings(regularization=0.0))
    projection = ContactRows(6)  # the projection's rows without a force box: the shared ones
    print(f"\nForce planner, {len(cases)} stances ({sum(s.in_stance.sum() == 5 for s in cases)} with 5 legs)")
    print(f"{'':34}{'variables':>10}{'constraints':>13}{'median ms':>11}{'vs naive':>10}")
    print(f"{'paper (Gurobi)':34}{PAPER_VARIABLES:>10}{PAPER_CONSTRAINTS:>13}{PAPER_MS:>11.3f}"
          f"{naive_plan / PAPER_MS:>9.2f}x")
    print(f"{'naive cvxpy+Clarabel, rebuilt':34}{reference.n_variables:>10}{reference.n_constraints:>13}"
          f"{naive_plan:>11.3f}{1.0:>9.2f}x")
    print(f"{'fast path, Clarabel API, updated':34}{six.n_variables:>10}{six.n_constraints:>13}"
          f"{fast_plan:>11.3f}"
          f"{naive_plan / fast_plan:>9.2f}x")
    print(f"  target <= 0.5 ms per instant: {'met' if fast_plan <= 0.5 else 'NOT met'};"
          f" {PAPER_MS / fast_plan:.1f}x the paper's 10 ms")
    print(f"\nSafety projection, {len(proposals)} proposals (plan + 30 N noise; {shortcut} needed no "
          "interior-point solve)")
    print(f"{'naive cvxpy+Clarabel, rebuilt':34}{18:>10}{'':>13}{naive_proj:>11.3f}{1.0:>9.2f}x")
    print(f"{'fast path, Clarabel API, updated':34}{projection.nx:>10}{projection.m:>13}{fast_proj:>11.3f}"
          f"{naive_proj / fast_proj:>9.2f}x")
    print(f"  target <= 0.3 ms per projection: {'met' if fast_proj <= 0.3 else 'NOT met'}")
    print(f"load average after the run: {os.getloadavg()[0]:.2f}")

    if args.sweep:
        stance = nominal_stance(hexapod)
        print("\nnormal_weight sweep on the nominal stance (w = normal_weight / m g)")
        print(f"{'normal_weight':>14}{'S_tau':>8}{'S_mu':>8}{'sum f_n [N]':>13}")
        for weight in (0.0, 0.05, 0.1, 0.12, 0.13, 0.14, 0.15, 0.2, 0.5, 1.0):
            r = ForcePlanner(hexapod, ForceSettings(normal_weight=weight)).solve(stance)
            print(f"{weight:>14.2f}{r.s_tau:>8.2f}{r.s_mu:>8.2f}{r.forces_local[:, 0].sum():>13.1f}")


if __name__ == "__main__":
    main()
