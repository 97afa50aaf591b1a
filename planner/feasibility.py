"""The feasible region for climbing non-parallel walls over (alpha, mu) (paper V-C, Fig. 8).

Each grid point runs the two-step planner on :func:`planner.scenarios.angled` walls (the distance
between the middle legs fixed) and is labelled

* ``success``: postures and forces with S_mu, S_tau >= 1 at every instant,
* ``force_failure``: postures exist, but some instant has no such forces,
* ``kinematic_failure``: no posture plan (the toes cannot reach the walls) or a toe out of reach,

the three :class:`~planner.status.Status` values of a :class:`~planner.climb.ClimbPlan`.

The postures do not depend on mu (the posture planner never reads it), so each alpha is planned
once and only the force stage is re-run for every mu (:func:`planner.climb.replan_forces`); for
the same reason a point feasible at some mu stays feasible at any higher mu. Alphas run in
parallel over local processes or Ray (:mod:`planner.parallel`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from planner.climb import plan_climb, replan_forces
from planner.errors import InvalidInputError
from planner.force.planner import DEFAULT_S_MU, ForceSettings
from planner.model.robot import Hexapod
from planner.parallel import Backend, parallel_map
from planner.posture.planner import PostureSettings
from planner.status import Status
from planner.terrain import scenarios

LABELS = (Status.SUCCESS, Status.FORCE_FAILURE, Status.KINEMATIC_FAILURE)
"""What each grid label (an index into this) stands for."""
SUCCESS, FORCE_FAILURE, KINEMATIC_FAILURE = range(3)


@dataclass(frozen=True, eq=False)
class FeasibilityGrid:
    """Labels over the (alpha, mu) grid.

    Attributes:
        alphas: horizontal wall angles, (A,) [deg].
        mus: friction coefficients, (U,).
        labels: index into :data:`LABELS` per point, (A, U) int.
        reasons: the planner's reason per point ("" on success), A lists of U strings.
        payload: extra mass carried [kg].
        rounds: rounds planned per point.
        climb: height climbed per point [m].
    """

    alphas: np.ndarray
    mus: np.ndarray
    labels: np.ndarray
    reasons: list
    payload: float
    rounds: int
    climb: float

    def label(self, alpha: float, mu: float) -> Status:
        """The label of the grid point nearest (alpha [deg], mu)."""
        i = int(np.argmin(np.abs(self.alphas - alpha)))
        j = int(np.argmin(np.abs(self.mus - mu)))
        return LABELS[self.labels[i, j]]

    def save(self, path: str | Path) -> None:
        """Write the grid as JSON."""
        Path(path).write_text(json.dumps({
            "alphas": self.alphas.tolist(), "mus": self.mus.tolist(), "labels": self.labels.tolist(),
            "label_names": [str(label) for label in LABELS], "reasons": self.reasons, "payload": self.payload,
            "rounds": self.rounds, "climb": self.climb}))

    @classmethod
    def load(cls, path: str | Path) -> FeasibilityGrid:
        data = json.loads(Path(path).read_text())
        return cls(np.array(data["alphas"]), np.array(data["mus"]), np.array(data["labels"], dtype=int),
                   data["reasons"], data["payload"], data["rounds"], data["climb"])

    def plot(self, path: str | Path | None = None):
        """The three regions like the paper's feasible-region figure."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap
        from matplotlib.patches import Patch

        colors = ("#9ecae1", "#fdae6b", "#d9d9d9")
        fig, ax = plt.subplots(figsize=(7, 5))
        ax.pcolormesh(self.alphas, self.mus, self.labels.T, cmap=ListedColormap(colors), vmin=-0.5,
                      vmax=2.5, shading="nearest")
        ax.set_xlabel("horizontal angle between the walls alpha [deg]")
        ax.set_ylabel("friction coefficient mu")
        ax.set_title(f"Feasible region, {self.rounds} rounds, payload {self.payload:g} kg")
        handles = [Patch(color=c, label=label.label) for c, label in zip(colors, LABELS)]
        ax.legend(handles=handles, loc="upper right")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig


def _alpha_row(task: tuple) -> tuple[int, list[int], list[str]]:
    index, alpha, mus, payload, rounds, climb, s_mu, time_limit = task
    terrain = scenarios.angled(float(alpha), climb=climb, mu=float(max(mus)))
    plan = plan_climb(terrain, rounds, hexapod=Hexapod(), posture=PostureSettings(time_limit=time_limit),
                      force=ForceSettings(s_mu=s_mu), payload=payload)
    labels, reasons = [], []
    for mu in mus:
        if plan.status == "kinematic_failure":
            result = plan
        else:
            result = replan_forces(plan, terrain.with_mu(float(mu)))
        labels.append(LABELS.index(result.status))
        reasons.append(result.reason)
    return index, labels, reasons


def feasibility_grid(alphas, mus, payload: float = 0.0, rounds: int = 2, climb: float = 0.2,
                     s_mu: float = DEFAULT_S_MU, processes: int | None = None, progress: bool = True,
                     time_limit: float = 30.0, backend: Backend | None = None) -> FeasibilityGrid:
    """Label every (alpha, mu) point; see the module docstring.

    Args:
        alphas: wall angles [deg], (A,).
        mus: friction coefficients (> 0), (U,).
        payload: extra mass at the centre of mass [kg].
        rounds, climb: the climb planned at each point (short: the region is about the walls).
        s_mu: the friction safety factor the force planner imposes.
        processes: worker processes (default: all cores; 1 runs in this process).
        progress: show a progress bar over the alphas.
        time_limit: posture solver time limit per alpha [s].
        backend: where the alphas run (default: local processes, ``processes`` of them).
    """
    alphas, mus = np.asarray(alphas, dtype=float), np.asarray(mus, dtype=float)
    if alphas.ndim != 1 or mus.ndim != 1 or not len(alphas) or not len(mus):
        raise InvalidInputError("alphas and mus must be non-empty 1-D sequences")
    if np.any(mus <= 0) or not np.all(np.isfinite(mus)):
        raise InvalidInputError(f"every mu must be positive, got {mus}")
    backend = backend or Backend(processes=processes)
    tasks = [(i, a, mus.tolist(), payload, rounds, climb, s_mu, time_limit) for i, a in enumerate(alphas)]
    labels = np.zeros((len(alphas), len(mus)), dtype=int)
    reasons: list = [None] * len(alphas)
    results = parallel_map(_alpha_row, tasks, backend, ordered=False)
    for index, row, why in tqdm(results, total=len(tasks), desc="feasibility (alphas)", disable=not progress):
        labels[index], reasons[index] = row, why
    return FeasibilityGrid(alphas, mus, labels, reasons, payload, rounds, climb)


def parse_range(text: str) -> np.ndarray:
    """``"start:stop:step"`` (stop included) or a comma-separated list, as an array."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0:
                raise ValueError
            return np.round(np.arange(start, stop + step / 2, step), 10)
        return np.array([float(v) for v in text.split(",")])
    except ValueError as err:
        raise InvalidInputError(
            f"a range is 'start:stop:step' with step > 0 or a list 'a,b,c'; got {text!r}") from err
