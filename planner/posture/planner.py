"""The posture planner: settings, the checks before solving, and the choice of backend.

Backends (one module each, all solving the same :class:`~planner.posture.formulation.Formulation`):

* ``solver="bnb"`` (default): the project's own branch-and-bound over region assignments with
  Clarabel solving each node's convex relaxation (:mod:`planner.posture.bnb`): 10-100x faster than
  SCIP on the terrains of :func:`planner.terrain_suite` (obstacle, 8 rounds: proven optimal in
  ~0.1 s against ~11 s; bench/posture_planner.py), never a worse optimum (``tests/planner/posture``:
  SCIP proves a plan 3 % dearer than the B&B's optimal on the suite's steps-3);
* ``solver="scip"`` (the reference): the MICP built directly in SCIP through pyscipopt
  (:mod:`planner.posture.scip`);
* ``solver="gurobi"``: gurobipy, only when asked for; raises
  :class:`~planner.errors.SolverUnavailableError` without a licence that holds the problem
  (:mod:`planner.posture.gurobi`);
* ``method="nlp"``: the postures again with exact rotations by CasADi + IPOPT for a fixed region
  assignment (:mod:`planner.posture.nlp`).

When the problem is mirror-symmetric (x -> -x, left <-> right legs,
:meth:`~planner.posture.formulation.Formulation.is_mirror_symmetric`) the MICP backends add the
valid symmetry-breaking row ``sum_j pitch[j] >= 0``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from planner.errors import InvalidInputError
from planner.model.robot import HexapodParams
from planner.posture.bnb import solve_bnb
from planner.posture.formulation import Formulation, PostureWeights, StartPosture, StepBounds
from planner.posture.gurobi import solve_gurobi
from planner.posture.nlp import solve_nlp
from planner.posture.result import PosturePlan, not_found_plan, region_choice_from_names
from planner.posture.scip import solve_scip
from planner.terrain.walls import Terrain

SOLVERS = ("scip", "bnb", "gurobi")
"""The MICP backends, by name."""
METHODS = ("micp", "nlp")
"""``"micp"``: linearised rotation, regions chosen; ``"nlp"``: exact rotation, regions given."""


@dataclass(frozen=True, eq=False)
class PostureSettings:
    """What the posture planner solves for and how: the settings stored with every plan it makes.

    Attributes:
        steps: step bounds between rounds (constraints A, B).
        weights: cost weights.
        interleaved: also keep each toe in the workspace of the next round's body, so that leg
            steps and body pushes may interleave within a round (stricter).
        method: ``"micp"`` (linearised rotation, regions chosen) or ``"nlp"`` (exact rotation,
            regions given by an assignment or, when none is given, by solving the MICP first).
        solver: the MICP backend, one of :data:`SOLVERS`.
        rel_gap: relative optimality gap at which the MICP stops (proven).
        time_limit: wall-time limit of the solver [s]; the result says when it was hit.
        threads: threads of the branch-and-bound (``solver="bnb"``): the search and helpers that
            solve the nodes it takes next (:class:`~planner.posture.bnb.Lookahead`); the plan is
            the same for any number, 1 runs no helper. Default 3, the search and two helpers: the
            search's own thread is mostly Python (branching, propagation) and waiting, and on two
            cores two helpers beat one on the obstacle climbs (docs/ARCHITECTURE.md, Solvers).
    """

    steps: StepBounds = field(default_factory=StepBounds)
    weights: PostureWeights = field(default_factory=PostureWeights)
    interleaved: bool = False
    method: str = "micp"
    solver: str = "bnb"
    rel_gap: float = 1e-4
    time_limit: float = 60.0
    threads: int = 3

    def __post_init__(self) -> None:
        if not isinstance(self.steps, StepBounds) or not isinstance(self.weights, PostureWeights):
            raise InvalidInputError("PostureSettings.steps must be a StepBounds and .weights a "
                                    "PostureWeights")
        if self.method not in METHODS:
            raise InvalidInputError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.solver not in SOLVERS:
            raise InvalidInputError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if not np.isfinite(self.rel_gap) or not 0 <= self.rel_gap < 1:
            raise InvalidInputError(f"rel_gap must be in [0, 1), got {self.rel_gap}")
        if not np.isfinite(self.time_limit) or self.time_limit <= 0:
            raise InvalidInputError(f"time_limit must be positive [s], got {self.time_limit}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, (int, np.integer)) \
                or self.threads < 1:
            raise InvalidInputError(f"threads must be a positive integer, got {self.threads!r}")
        object.__setattr__(self, "threads", int(self.threads))
        object.__setattr__(self, "interleaved", bool(self.interleaved))
        object.__setattr__(self, "rel_gap", float(self.rel_gap))
        object.__setattr__(self, "time_limit", float(self.time_limit))

    def replace(self, **changes) -> PostureSettings:
        """These settings with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """What defines the plans these settings make (``threads`` is left out: the same plan for
        any number, so a plan's stored settings and the keys made from them do not depend on it)."""
        return {"steps": self.steps.to_dict(), "weights": self.weights.to_dict(),
                "interleaved": self.interleaved, "method": self.method, "solver": self.solver,
                "rel_gap": self.rel_gap, "time_limit": self.time_limit}

    @classmethod
    def from_dict(cls, data: dict) -> PostureSettings:
        values = dict(data)
        values["steps"] = StepBounds(**values.get("steps", {}))
        values["weights"] = PostureWeights(**values.get("weights", {}))
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise InvalidInputError(f"PostureSettings: unknown keys {sorted(unknown)}; valid: "
                                    f"{sorted(names)}")
        return cls(**values)


class PosturePlanner:
    """Plans M postures from a terrain's start to its goal (paper IV-A).

    Args:
        params: the robot (workspace centres and radius come from it).
        settings: what to solve for and how (:class:`PostureSettings`).
    """

    def __init__(self, params: HexapodParams | None = None, settings: PostureSettings | None = None) -> None:
        if settings is not None and not isinstance(settings, PostureSettings):
            raise InvalidInputError(f"settings must be a PostureSettings, got {type(settings).__name__}")
        self.params = params if params is not None else HexapodParams()
        self.settings = settings if settings is not None else PostureSettings()

    def formulation(self, terrain: Terrain, rounds: int, start: StartPosture | None = None) -> Formulation:
        """The problem as data (what every backend solves); ``start``: round 0 given (default: the
        terrain's start with the toes at their nearest footholds)."""
        if not isinstance(terrain, Terrain):
            raise InvalidInputError(f"terrain must be a planner.Terrain, got {type(terrain).__name__}")
        if not isinstance(rounds, (int, np.integer)) or isinstance(rounds, bool) or rounds < 1:
            raise InvalidInputError(f"rounds must be a positive integer, got {rounds!r}")
        s = self.settings
        if start is not None and not isinstance(start, StartPosture):
            raise InvalidInputError(f"start must be a StartPosture, got {type(start).__name__}")
        return Formulation(terrain, int(rounds), self.params, s.steps, s.weights, s.interleaved, start)

    def plan(self, terrain: Terrain, rounds: int, assignment=None,
             warm_start: PosturePlan | None = None, start: StartPosture | None = None) -> PosturePlan:
        """Plan ``rounds`` postures on ``terrain``.

        Args:
            terrain: walls, start and goal.
            rounds: M, the number of rounds to plan.
            assignment: for the NLP, the region name of each toe in rounds 1..M, M tuples of 6.
            warm_start: a previous plan of the same problem used as the MICP's first incumbent
                (SCIP, Gurobi; the branch-and-bound takes its regions) or the NLP's initial guess.
            start: round 0 given, e.g. measured (default: the terrain's start).
        """
        began = time.perf_counter()
        s = self.settings
        form = self.formulation(terrain, rounds, start)
        if s.method == "nlp" and assignment is not None:
            region_choice_from_names(form, assignment)  # misuse raises before any check or solve
        blocked = form.precheck()
        if blocked is not None:
            return not_found_plan(form, blocked[0], blocked[1], s.method, s.solver, began)
        if s.method == "nlp":
            if assignment is None:
                micp = PosturePlanner(self.params, s.replace(method="micp")).plan(terrain, rounds,
                                                                                  start=start)
                if not micp.found:
                    return micp
                assignment, guess = micp.regions[1:], micp
            else:
                guess = warm_start
            return solve_nlp(form, assignment, guess, s.time_limit, began)
        if s.solver == "scip":
            return solve_scip(form, s.rel_gap, s.time_limit, warm_start, began)
        if s.solver == "gurobi":
            return solve_gurobi(form, s.rel_gap, s.time_limit, warm_start, began)
        return solve_bnb(form, s.rel_gap, s.time_limit, began, warm_start, s.threads)
