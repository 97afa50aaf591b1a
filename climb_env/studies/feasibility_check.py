"""Validate the planner's (alpha, mu) feasibility labels in simulation (issue: feasible region).

For a sample of grid points the expert climbs the angled walls in TwoWallClimb-v0 and the outcome
(climbs, slips, falls) is compared with the planner's label:

* a **success** point runs the plan made at that mu; the label matches when the robot climbs;
* a **force failure** point has postures but no safe forces at its mu, so the simulation runs the
  same postures planned at the grid's largest mu (where forces exist) on walls with the point's
  mu, the expert re-solving at every step; the label matches when the robot slips or falls;
* a **kinematic failure** point has no postures to execute and is not simulated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from climb_env.studies.episode import expert_climb
from planner import ClimbPlan, FeasibilityGrid, plan_climb, replan_forces, scenarios
from planner.feasibility import FORCE_FAILURE, KINEMATIC_FAILURE, LABELS, SUCCESS


@dataclass(frozen=True)
class SimulatedPoint:
    """One validated grid point: its planner label, what the simulation did, and why."""

    alpha: float
    mu: float
    label: str
    outcome: str
    matches: bool
    reason: str


def sample_points(grid: FeasibilityGrid, count: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Up to ``count`` grid indices, half success and half force-failure points: about half of each
    from the boundary between the two (where a label is most likely wrong), the rest at random."""
    chosen: list[tuple[int, int]] = []
    share = max(1, count // 2)
    for label in (SUCCESS, FORCE_FAILURE):
        cells = [tuple(c) for c in np.argwhere(grid.labels == label)]
        boundary = [c for c in cells
                    if any(0 <= c[1] + d < grid.labels.shape[1] and grid.labels[c[0], c[1] + d] != label
                           for d in (-1, 1))]
        rest = [c for c in cells if c not in boundary]
        from_boundary = min(len(boundary), max(1, share // 2))
        picks = [boundary[k] for k in np.linspace(0, len(boundary) - 1, from_boundary).round().astype(int)]
        picks = list(dict.fromkeys(picks))
        if rest and len(picks) < share:
            extra = rng.choice(len(rest), min(share - len(picks), len(rest)), replace=False)
            picks += [rest[k] for k in extra]
        chosen += picks
    return chosen


def validate_feasibility(grid: FeasibilityGrid | str | Path, count: int = 10, seed: int = 0,
                         progress: bool = True) -> list[SimulatedPoint]:
    """Simulate ``count`` sampled points of ``grid`` (or of the grid saved at that path; see the
    module docstring)."""
    if not isinstance(grid, FeasibilityGrid):
        grid = FeasibilityGrid.load(grid)
    rng = np.random.default_rng(seed)
    results = []
    plans: dict[float, ClimbPlan] = {}
    for i, j in tqdm(sample_points(grid, count, rng), desc="simulating grid points", disable=not progress):
        alpha, mu = float(grid.alphas[i]), float(grid.mus[j])
        label = LABELS[grid.labels[i, j]]
        if grid.labels[i, j] == KINEMATIC_FAILURE:
            continue
        if alpha not in plans:
            terrain = scenarios.angled(alpha, climb=grid.climb, mu=float(grid.mus.max()))
            plans[alpha] = plan_climb(terrain, grid.rounds, payload=grid.payload)
        base = plans[alpha]
        at_mu = replan_forces(base, base.terrain.with_mu(mu))
        plan = at_mu if at_mu.found else base
        if not plan.found:
            results.append(SimulatedPoint(alpha, mu, label, "not simulated", False, plan.reason))
            continue
        climb = expert_climb(plan, mu, seed)
        outcome, why = climb.outcome, climb.reason
        matches = (outcome == "climbs") == (grid.labels[i, j] == SUCCESS)
        results.append(SimulatedPoint(alpha, mu, label, outcome, matches, why))
    return results


def feasibility_summary(points: list[SimulatedPoint]) -> str:
    """A markdown table of the simulated points and the agreement rate."""
    lines = ["| alpha [deg] | mu | planner | simulation | agree |", "|---:|---:|---|---|---|"]
    for p in points:
        agree = "yes" if p.matches else "no"
        lines.append(f"| {p.alpha:g} | {p.mu:.2f} | {p.label} | {p.outcome} | {agree} |")
    agree = sum(p.matches for p in points)
    lines.append(f"\n{agree} of {len(points)} simulated points agree with the planner's label.")
    return "\n".join(lines)
