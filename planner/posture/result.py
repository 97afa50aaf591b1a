"""The posture planner's result, a value: :class:`PosturePlan`, and how every backend makes one."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.errors import InvalidInputError
from planner.legs import LEG_NAMES, N_LEGS, wall_of
from planner.posture.formulation import Formulation
from planner.status import Status


@dataclass(frozen=True, eq=False)
class PosturePlan:
    """The posture planner's result (docs/ARCHITECTURE.md, Contracts).

    Attributes:
        found: whether ``com``, ``rpy``, ``toes`` and ``regions`` hold a feasible plan.
        status: ``Status.OPTIMAL``, ``FEASIBLE`` (a plan, optimality not proven within the limits),
            ``INFEASIBLE``, ``UNREACHABLE_GOAL``, ``NO_CONTACT``, ``TIME_LIMIT`` or ``SOLVER_ERROR``.
        reason: why nothing was found, or what limited the result; ``""`` when optimal.
        method: ``"micp"`` or ``"nlp"``.
        solver: ``"scip"``, ``"bnb"``, ``"gurobi"`` or ``"ipopt"``.
        cost: objective value of the plan (``nan`` when not found).
        gap: relative optimality gap proven by the solver (0 for the NLP's local optimum,
            ``inf`` when unknown).
        solve_time: wall time of the whole call, set-up included [s].
        n_continuous, n_binary, n_constraints: problem sizes (the paper's Table II counts).
        com: COM per round including the start, shape (M+1, 3) [m].
        rpy: roll, pitch, yaw per round including the start, shape (M+1, 3) [rad].
        toes: toe positions per round including the start, shape (M+1, 6, 3) [m].
        regions: the region name of each toe in each round, M+1 tuples of 6 names.
        goal_toes: the goal stance q_g, shape (6, 3) [m].
        time_to_first: time at which the solver held its first plan within 1 % of the returned
            cost [s].
        nodes: the search's size: relaxations the branch-and-bound solved, nodes SCIP or Gurobi
            processed (0 for the NLP).
    """

    found: bool
    status: Status
    reason: str
    method: str
    solver: str
    cost: float
    gap: float
    solve_time: float
    n_continuous: int
    n_binary: int
    n_constraints: int
    com: np.ndarray
    rpy: np.ndarray
    toes: np.ndarray
    regions: tuple[tuple[str, ...], ...]
    goal_toes: np.ndarray
    time_to_first: float = float("nan")
    nodes: int = 0

    @property
    def rounds(self) -> int:
        """M, the number of planned rounds."""
        return len(self.com) - 1

    @property
    def goal_distance(self) -> float:
        """Largest distance of a final toe from its goal position [m] (the goal is a cost, not a
        constraint: a found plan may stop short of it when the rounds do not suffice)."""
        return float(np.max(np.linalg.norm(self.toes[-1] - self.goal_toes, axis=1)))


def not_found_plan(form: Formulation, status: Status, reason: str, method: str, solver: str, start: float,
                   nodes: int = 0) -> PosturePlan:
    """A not-found :class:`PosturePlan` carrying ``status`` and ``reason``; ``start`` is the
    ``time.perf_counter()`` of the call."""
    m = form.rounds
    return PosturePlan(
        found=False, status=Status(status), reason=reason, method=method, solver=solver, cost=float("nan"),
        gap=float("inf"), solve_time=time.perf_counter() - start, n_continuous=form.n,
        n_binary=form.n_binary, n_constraints=form.n_constraints,
        com=np.full((m + 1, 3), np.nan), rpy=np.full((m + 1, 3), np.nan),
        toes=np.full((m + 1, N_LEGS, 3), np.nan), regions=(), goal_toes=form.goal_toes, nodes=nodes)


def found_plan(form: Formulation, x: np.ndarray, choice: dict[tuple[int, int], int], *, status: Status,
               reason: str, method: str, solver: str, gap: float, start: float,
               time_to_first: float = float("nan"), nodes: int = 0) -> PosturePlan:
    """A found :class:`PosturePlan` from a solution vector and region choice {(round, leg): r}."""
    com, rpy, toes = form.postures(x)
    names = [form.start_regions] + [
        tuple(form.regions[choice[(j, i)]].name for i in range(N_LEGS)) for j in range(1, form.rounds + 1)]
    return PosturePlan(
        found=True, status=Status(status), reason=reason, method=method, solver=solver, cost=form.cost_of(x),
        gap=gap, solve_time=time.perf_counter() - start, n_continuous=form.n, n_binary=form.n_binary,
        n_constraints=form.n_constraints, com=com, rpy=rpy, toes=toes, regions=tuple(names),
        goal_toes=form.goal_toes, time_to_first=time_to_first, nodes=nodes)


def given_plan(com: np.ndarray, rpy: np.ndarray, toes: np.ndarray, regions,
               goal_toes: np.ndarray) -> PosturePlan:
    """A plan that was not solved for here (a warm start made of a previous plan's rounds): found,
    its status ``FEASIBLE``, its cost and sizes unknown."""
    return PosturePlan(
        found=True, status=Status.FEASIBLE, reason="given", method="micp", solver="given", cost=float("nan"),
        gap=float("inf"), solve_time=0.0, n_continuous=0, n_binary=0, n_constraints=0,
        com=np.asarray(com, dtype=float), rpy=np.asarray(rpy, dtype=float),
        toes=np.asarray(toes, dtype=float),
        regions=tuple(tuple(r) for r in regions), goal_toes=np.asarray(goal_toes, dtype=float))


def region_choice_from_names(form: Formulation, assignment) -> dict[tuple[int, int], int]:
    """{(round, leg): region index} from M tuples of six region names; checks each name's wall."""
    if len(assignment) != form.rounds or any(len(row) != N_LEGS for row in assignment):
        raise InvalidInputError(f"assignment must be {form.rounds} rounds of 6 region names")
    index = {r.name: k for k, r in enumerate(form.regions)}
    choice = {}
    for j, row in enumerate(assignment, start=1):
        for leg, name in enumerate(row):
            if name not in index:
                raise InvalidInputError(f"assignment round {j}: unknown region {name!r}; the terrain "
                                        f"has {list(index)}")
            if form.regions[index[name]].wall != wall_of(leg):
                raise InvalidInputError(f"assignment round {j}: leg {LEG_NAMES[leg]} must stay on the "
                                        f"{wall_of(leg)} wall, got region {name!r}")
            choice[(j, leg)] = index[name]
    return choice


def time_to_within(history: list[tuple[float, float]], cost: float, tol: float = 0.01) -> float:
    """First time in ``history`` [(t, cost)] at which the cost was within ``tol`` of ``cost``."""
    for t, value in history:
        if value <= cost + tol * abs(cost):
            return t
    return float("nan")
