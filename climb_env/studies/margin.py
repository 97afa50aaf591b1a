"""The margin study: does the safety factor the plans are made with survive execution?

For each terrain of a suite (:func:`planner.terrain_suite`) the postures are planned once (the
posture planner never reads mu); then for each friction coefficient of a grid the force stage is
re-run at the planner's S_mu, and

* where the plan is feasible, the expert climbs it in ``TwoWallClimb-v0``: does it climb, how low
  does the measured S_mu of the loaded stance toes go, how far does a loaded toe slip;
* below the planner's own least feasible mu (``mu_min``), the plan made at ``mu_min`` is climbed on
  slipperier walls, down to where it fails: the simulated ``mu_min``. A margin S_mu = 1.8 that
  survives execution lets that plan climb walls down to about ``mu_min / 1.8``.

The episodes run over local processes or Ray (:mod:`planner.parallel`) with a progress bar. The
plans are cached in a folder, so that a study with other environment settings reuses them, and so
is each finished climb (keyed by its plan, mu, settings and seed), so that a study cut off part-way
resumes where it stopped; delete the folder after changing the code the climbs run. Results: a
table per terrain, a heat map (terrain x mu) and every episode in JSON.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from climb_env.studies.episode import expert_climb
from planner import (
    Backend,
    ClimbPlan,
    ForceSettings,
    PostureSettings,
    SuiteTerrain,
    parallel_map,
    plan_climb,
    replan_forces,
)

MUS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2)
"""The friction coefficients of the study's grid: each terrain's plan is made at every one, and
climbed where it is feasible and below its mu_min down to the first failure."""
TARGET_S_MU = 1.3
"""The least measured S_mu a climb planned at S_mu = 1.8 should keep (the study's pass mark)."""


@dataclass(frozen=True)
class MarginPoint:
    """One terrain at one friction coefficient.

    Attributes:
        terrain, family, holdout: which suite terrain.
        mu: the walls' friction coefficient.
        planned_mu: the mu the executed plan's forces were made for (``mu`` itself, or the
            terrain's ``mu_min`` below it); NaN when nothing was simulated.
        feasible: whether the plan is feasible at ``mu`` (forces at S_mu at every instant).
        outcome: ``"climbs"``, ``"slips"``, ``"falls"`` or ``"not simulated"``.
        reason: the plan's reason when infeasible, else the episode's termination reason.
        min_s_mu: least measured S_mu of the loaded stance toes (NaN when not simulated).
        max_slip: largest loaded-toe slip [m] (NaN when not simulated).
        steps, seconds: the episode's length [control steps] and wall time [s].
    """

    terrain: str
    family: str
    holdout: bool
    mu: float
    planned_mu: float
    feasible: bool
    outcome: str
    reason: str
    min_s_mu: float
    max_slip: float
    steps: int
    seconds: float


@dataclass(frozen=True)
class MarginStudy:
    """The study's points, the grid and the settings it ran with."""

    points: tuple[MarginPoint, ...]
    mus: tuple[float, ...]
    s_mu: float
    settings: dict

    def terrains(self) -> list[str]:
        return list(dict.fromkeys(p.terrain for p in self.points))

    def summary(self) -> list[dict]:
        """One row per terrain: the planner's and the simulated mu_min, the least measured S_mu over
        the climbs of feasible plans, the largest slip there, and whether every feasible plan climbed."""
        rows = []
        for name in self.terrains():
            points = [p for p in self.points if p.terrain == name]
            feasible = [p for p in points if p.feasible]
            climbed = [p.mu for p in points if p.outcome == "climbs"]
            rows.append({
                "terrain": name, "family": points[0].family, "holdout": points[0].holdout,
                "planner_mu_min": min((p.mu for p in feasible), default=math.nan),
                "simulated_mu_min": min(climbed, default=math.nan),
                "feasible": len(feasible), "climbed": sum(p.outcome == "climbs" for p in feasible),
                "min_s_mu": min((p.min_s_mu for p in feasible if p.outcome != "not simulated"),
                                default=math.nan),
                "max_slip": max((p.max_slip for p in feasible if p.outcome != "not simulated"),
                                default=math.nan)})
        return rows

    def table(self) -> str:
        """The summary as a markdown table, then the totals (holdout terrains counted apart)."""
        lines = ["| terrain | family | planner mu_min | simulated mu_min | climbs where feasible | "
                 "least measured S_mu | largest slip [mm] |", "|---|---|---|---|---|---|---|"]

        def number(value: float, digits: int = 2) -> str:
            return "-" if math.isnan(value) else f"{value:.{digits}f}"

        rows = self.summary()
        for r in rows:
            name = r["terrain"] + (" (holdout)" if r["holdout"] else "")
            lines.append(f"| {name} | {r['family']} | {number(r['planner_mu_min'])} | "
                         f"{number(r['simulated_mu_min'])} | {r['climbed']}/{r['feasible']} | "
                         f"{number(r['min_s_mu'])} | {number(1e3 * r['max_slip'], 1)} |")
        for label, subset in (("tuned", [r for r in rows if not r["holdout"]]),
                              ("holdout", [r for r in rows if r["holdout"]])):
            if not subset:
                continue
            feasible = sum(r["feasible"] for r in subset)
            climbed = sum(r["climbed"] for r in subset)
            least = min((r["min_s_mu"] for r in subset if not math.isnan(r["min_s_mu"])), default=math.nan)
            below = sum(p.feasible and p.min_s_mu < TARGET_S_MU for p in self.points
                        if p.terrain in {r["terrain"] for r in subset})
            lines.append(f"\n{label}: {len(subset)} terrains, the expert climbed {climbed} of {feasible} "
                         f"feasible plans; least measured S_mu {number(least)} ({below} climbs below "
                         f"{TARGET_S_MU})")
        return "\n".join(lines)

    def plot(self, path: str | Path) -> Path:
        """A heat map, terrain x mu: the outcome as a colour, the least measured S_mu as text."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap
        from matplotlib.patches import Patch, Rectangle

        from planner.plots import save_figure

        names = self.terrains()
        mus = sorted({p.mu for p in self.points})
        codes = {"not simulated": 0, "climbs": 1, "slips": 2, "falls": 3}
        grid = np.zeros((len(names), len(mus)))   # a point never reached was not simulated
        fig, ax = plt.subplots(figsize=(max(8.0, 1.5 + 0.8 * len(mus)), 1.6 + 0.3 * len(names)))
        for p in self.points:
            i, j = names.index(p.terrain), mus.index(p.mu)
            grid[i, j] = codes[p.outcome]
            if not p.feasible and p.outcome != "not simulated":   # the plan at mu_min, slipperier walls
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", lw=0, alpha=0.4))
            if not math.isnan(p.min_s_mu):
                style = "bold" if p.feasible and p.min_s_mu < TARGET_S_MU else "normal"
                ax.text(j, i, f"{p.min_s_mu:.2f}", ha="center", va="center", fontsize=7, fontweight=style)
        colors = ("#e0e0e0", "#8fd18f", "#f4b26b", "#e06666")
        ax.imshow(grid, cmap=ListedColormap(colors), vmin=-0.5, vmax=3.5, aspect="auto")
        ax.set_xticks(range(len(mus)), [f"{m:.2f}" for m in mus], fontsize=7)
        labels = [n + (" *" if any(p.holdout for p in self.points if p.terrain == n) else "") for n in names]
        ax.set_yticks(range(len(names)), labels, fontsize=7)
        ax.set_xlabel("friction coefficient mu of the walls")
        ax.set_title(f"Expert in TwoWallClimb-v0 on plans made at S_mu = {self.s_mu:g}: least measured S_mu "
                     f"of the loaded toes\n(bold: below {TARGET_S_MU}; hatched: the plan at the terrain's "
                     "mu_min on slipperier walls; * holdout terrain)", fontsize=8)
        ax.legend(handles=[Patch(color=c, label=k) for k, c in zip(codes, colors)], fontsize=7,
                  loc="upper left", bbox_to_anchor=(1.0, 1.0))
        return save_figure(fig, path, dpi=120)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps({"mus": list(self.mus), "s_mu": self.s_mu, "settings": self.settings,
                                          "points": [asdict(p) for p in self.points]}, indent=1))

    @classmethod
    def load(cls, path: str | Path) -> MarginStudy:
        data = json.loads(Path(path).read_text())
        return cls(tuple(MarginPoint(**p) for p in data["points"]), tuple(data["mus"]), data["s_mu"],
                   data["settings"])


def _plan_key(entry: SuiteTerrain, posture: PostureSettings, force: ForceSettings) -> str:
    text = json.dumps([entry.terrain.to_dict(), entry.rounds, entry.payload, posture.to_dict(),
                       force.to_dict()], sort_keys=True)
    return f"{entry.name}-{hashlib.sha1(text.encode()).hexdigest()[:12]}"


def _planned(task: tuple) -> tuple[str, ClimbPlan]:
    entry, posture, force, folder = task
    path = None if folder is None else Path(folder) / f"{_plan_key(entry, posture, force)}.json"
    if path is not None and path.exists():
        return entry.name, ClimbPlan.load(path)
    plan = plan_climb(entry.terrain, entry.rounds, posture=posture, force=force, payload=entry.payload)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        plan.save(path)
    return entry.name, plan


def _climbed(task: tuple) -> MarginPoint:
    entry, mu, plan, settings, seed, cache = task
    planned_mu = float(np.min(plan.mu))
    path = None
    if cache is not None:   # keyed by what made the plan (not its timings), the walls, the settings
        folder, plan_key = cache
        text = json.dumps([plan_key, planned_mu, mu, settings, seed], sort_keys=True, default=str)
        path = Path(folder) / f"{entry.name}-mu{mu:g}-{hashlib.sha1(text.encode()).hexdigest()[:12]}.json"
        if path.exists():
            return MarginPoint(**json.loads(path.read_text()))
    climb = expert_climb(plan, mu, seed, **settings)  # the body carries the plan's payload
    point = MarginPoint(entry.name, entry.family, entry.holdout, mu, planned_mu, planned_mu <= mu + 1e-12,
                        climb.outcome, climb.reason, climb.min_s_mu, climb.max_slip, climb.steps,
                        climb.seconds)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(asdict(point)))
    return point


def margin_study(suite: Sequence[SuiteTerrain], mus: Sequence[float] = MUS,
                 force: ForceSettings | None = None, posture: PostureSettings | None = None,
                 settings: dict | None = None, processes: int | None = None,
                 plan_dir: str | Path | None = None, climb_dir: str | Path | None = None, seed: int = 0,
                 progress: bool = True, backend: Backend | None = None) -> MarginStudy:
    """Run the study of the module docstring.

    Args:
        suite: the terrains.
        mus: the friction grid.
        force: the force settings the plans are made with (default: the planner's, S_mu = 1.8).
        posture: the posture settings (default: the branch-and-bound, 120 s limit).
        settings: :class:`~climb_env.EnvSettings` fields for every episode (the execution levers).
        processes: local worker processes (default: all cores; 1 runs here).
        plan_dir: a folder caching the plans (None: no cache).
        climb_dir: a folder caching each finished climb (None: no cache).
        seed: every episode's reset seed.
        backend: where the plans and climbs run (default: local processes, ``processes`` of them).
    """
    force = force if force is not None else ForceSettings()
    posture = posture if posture is not None else PostureSettings(solver="bnb", time_limit=120.0)
    settings = dict(settings or {})
    mus = tuple(sorted(float(m) for m in mus))
    backend = backend or Backend(processes=processes)

    def run(function, tasks):   # each worker runs at most 8 episodes: PyBullet worlds leak a little
        return parallel_map(function, tasks, backend, ordered=False, max_tasks_per_worker=8)

    tasks = [(entry, posture, force, None if plan_dir is None else str(plan_dir)) for entry in suite]
    plans = dict(tqdm(run(_planned, tasks), total=len(tasks), desc="planning the suite",
                      disable=not progress))
    points, climbs, below = [], [], {}
    for entry in suite:
        plan = plans[entry.name]
        cache = None if climb_dir is None else (str(climb_dir), _plan_key(entry, posture, force))
        at = {mu: (replan_forces(plan, plan.terrain.with_mu(mu)) if plan.rounds else plan) for mu in mus}
        feasible = [mu for mu in mus if at[mu].found]
        for mu in mus:
            if at[mu].found:
                climbs.append((entry, mu, at[mu], settings, seed, cache))
            elif not feasible or mu > feasible[0]:
                points.append(MarginPoint(entry.name, entry.family, entry.holdout, mu, math.nan, False,
                                          "not simulated", at[mu].reason[:300], math.nan, math.nan,
                                          0, 0.0))
        if feasible:   # the plan at mu_min on slipperier walls, from the grid's next lower mu down
            below[entry.name] = (entry, at[feasible[0]], sorted((m for m in mus if m < feasible[0]),
                                                                reverse=True), cache)
    bar = tqdm(total=len(climbs) + sum(len(b[2]) for b in below.values()), desc="climbing",
               disable=not progress)
    # waves: the feasible climbs and each terrain's first point below mu_min, then the next lower
    # point of every terrain whose last one climbed, until each has failed or the grid is done
    wave = climbs + [(entry, walls[0], lowest, settings, seed, cache)
                     for entry, lowest, walls, cache in below.values() if walls]
    while wave:
        done = []
        for point in run(_climbed, wave):
            done.append(point)
            bar.update()
        points += done
        wave = []
        for p in done:
            if p.feasible or p.outcome != "climbs":
                continue
            entry, lowest, walls, cache = below[p.terrain]
            lower = [m for m in walls if m < p.mu]
            if lower:
                wave.append((entry, lower[0], lowest, settings, seed, cache))
    bar.close()
    order = {entry.name: k for k, entry in enumerate(suite)}
    points.sort(key=lambda p: (order[p.terrain], p.mu))
    return MarginStudy(tuple(points), mus, force.s_mu, settings)
