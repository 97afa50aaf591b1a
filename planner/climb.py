"""The two-step planner end to end: posture plan, then the force planner at every gait instant.

``plan_climb`` runs the posture planner (section IV-A), expands its postures into the gait's
critical instants (:mod:`planner.gait`), evaluates IK and the limb stiffness algebraically
(constraints E, F) and solves the force SOCP at each instant (section IV-B, constraints G-K). The
:class:`ClimbPlan` it returns holds everything downstream code needs (the simulator executes it,
the plots draw it), the settings that made it (so that :func:`replan_forces` and the environment
solve the same problem again) and the statistics of the paper's Table II; it saves to and loads
from JSON.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from planner.errors import InvalidInputError, UnreachableError
from planner.force.planner import ForcePlanner, ForceSettings
from planner.gait import DEFAULT_LEG_ORDER, gait_instants
from planner.legs import N_LEGS
from planner.model.robot import Hexapod, HexapodParams
from planner.posture.formulation import StartPosture
from planner.posture.planner import PosturePlanner, PostureSettings
from planner.posture.result import PosturePlan, given_plan
from planner.status import Status
from planner.terrain.walls import Terrain

FORMAT_VERSION = 2
"""Version of the JSON a :class:`ClimbPlan` is saved as (1: before the settings were stored)."""

POSTURE_FIELDS = ("com", "rpy", "toes", "regions")
"""The :class:`ClimbPlan` fields with one row per posture (M+1)."""
INSTANT_FIELDS = ("instant_round", "instant_leg", "instant_kind", "instant_com", "instant_rpy",
                  "instant_toes", "in_stance", "instant_regions", "joint_angles", "normals", "mu", "forces",
                  "torques", "joint_targets", "s_mu", "s_tau", "mu_c_per_leg", "tau_c_per_leg",
                  "instant_found")
"""The :class:`ClimbPlan` fields with one row per gait instant (N)."""
_ARRAY_TYPES = {"instant_round": int, "instant_leg": int, "in_stance": bool, "instant_found": bool}
_NOT_ARRAYS = ("regions", "instant_kind", "instant_regions")


@dataclass(frozen=True)
class PlanStatistics:
    """The paper's Table II for one plan: sizes of the problems as built, and their solve times.

    Attributes:
        posture_method, posture_solver: how the postures were planned.
        posture_status: the posture planner's :class:`~planner.status.Status`.
        posture_continuous, posture_binary, posture_constraints: the posture MICP's sizes.
        posture_time: the posture planner's wall time, set-up included [s].
        posture_gap: its proven relative optimality gap.
        posture_cost: its objective value.
        n_instants: gait instants the force planner solved.
        force_variables, force_constraints: columns and rows of the force SOCPs, summed over the
            instants (each counted from the problem built, the force box included).
        force_time: the force planner's wall time over all instants, set-up included [s].
        total_time: the whole plan's wall time [s].
    """

    posture_method: str = ""
    posture_solver: str = ""
    posture_status: str = ""
    posture_continuous: int = 0
    posture_binary: int = 0
    posture_constraints: int = 0
    posture_time: float = 0.0
    posture_gap: float = float("inf")
    posture_cost: float = float("nan")
    n_instants: int = 0
    force_variables: int = 0
    force_constraints: int = 0
    force_time: float = 0.0
    total_time: float = 0.0

    @classmethod
    def of_posture(cls, posture: PosturePlan) -> PlanStatistics:
        """The posture part of the table."""
        return cls(posture.method, posture.solver, str(posture.status), posture.n_continuous,
                   posture.n_binary, posture.n_constraints, posture.solve_time, posture.gap, posture.cost)

    def replace(self, **changes) -> PlanStatistics:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, eq=False)
class ClimbPlan:
    """A planned climb: postures, gait instants and the forces at each (N instants, M rounds).

    Attributes:
        status: ``Status.SUCCESS``, ``Status.KINEMATIC_FAILURE`` (no posture plan, or a toe out of
            reach at an instant) or ``Status.FORCE_FAILURE`` (no forces with S_mu, S_tau at an
            instant).
        reason: why not a success ("" when it is).
        terrain: the walls it was planned on.
        params: the robot it was planned for.
        posture_settings: the posture planner's settings (the gait order ``interleaved`` among them).
        force_settings: the force planner's settings (S_mu among them).
        payload: extra mass at the centre of mass it was planned for [kg].
        com, rpy, toes: the postures, start included, (M+1, 3) [m], (M+1, 3) [rad], (M+1, 6, 3) [m].
        regions: region names per posture and toe, M+1 tuples of 6.
        instant_round, instant_leg: round (N,) and lifted/stepped leg (N,) of each instant.
        instant_kind: ``"lift"`` or ``"push"`` per instant, N strings.
        instant_com, instant_rpy, instant_toes: body pose and toes per instant, (N, 3), (N, 3), (N, 6, 3).
        in_stance: legs in stance per instant, (N, 6) bool.
        instant_regions: region names per instant and toe, N tuples of 6.
        joint_angles: IK per instant, (N, 6, 3) [rad].
        normals, mu: inward wall normal (N, 6, 3) and friction coefficient (N, 6) at each toe.
        forces: planned force of the wall on each toe, (N, 6, 3) [N], zero when lifted or not found.
        torques: joint torques J^T f, (N, 6, 3) [N m].
        joint_targets: servo set-points realising the forces, (N, 6, 3) [rad].
        s_mu, s_tau: safety factors per instant, (N,) (0 where no forces were found).
        mu_c_per_leg, tau_c_per_leg: per-leg mu_c (N, 6) and largest |tau| (N, 6) [N m].
        instant_found: whether the force planner found forces at each instant, (N,) bool.
        statistics: the Table II figures (sizes and solve times).
    """

    status: Status
    reason: str
    terrain: Terrain
    params: HexapodParams
    posture_settings: PostureSettings
    force_settings: ForceSettings
    payload: float
    com: np.ndarray
    rpy: np.ndarray
    toes: np.ndarray
    regions: tuple[tuple[str, ...], ...]
    instant_round: np.ndarray
    instant_leg: np.ndarray
    instant_kind: tuple[str, ...]
    instant_com: np.ndarray
    instant_rpy: np.ndarray
    instant_toes: np.ndarray
    in_stance: np.ndarray
    instant_regions: tuple[tuple[str, ...], ...]
    joint_angles: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    joint_targets: np.ndarray
    s_mu: np.ndarray
    s_tau: np.ndarray
    mu_c_per_leg: np.ndarray
    tau_c_per_leg: np.ndarray
    instant_found: np.ndarray
    statistics: PlanStatistics = PlanStatistics()

    @property
    def found(self) -> bool:
        """Whether the whole climb was planned (postures and forces at every instant)."""
        return self.status == Status.SUCCESS

    @property
    def rounds(self) -> int:
        return max(len(self.com) - 1, 0)

    @property
    def n_instants(self) -> int:
        return len(self.instant_kind)

    def first_rounds(self, rounds: int) -> ClimbPlan:
        """The plan cut after its first ``rounds`` rounds (postures 0..rounds and their instants)."""
        if not 1 <= rounds <= self.rounds:
            raise InvalidInputError(f"rounds must be in [1, {self.rounds}] for this plan, got {rounds}")
        keep = np.flatnonzero(np.asarray(self.instant_round) <= rounds)
        changes = {name: getattr(self, name)[:rounds + 1] for name in POSTURE_FIELDS}
        for name in INSTANT_FIELDS:
            value = getattr(self, name)
            changes[name] = value[keep] if isinstance(value, np.ndarray) else tuple(value[i] for i in keep)
        return dataclasses.replace(self, **changes)

    def spliced(self, rounds: int, rest: ClimbPlan) -> ClimbPlan:
        """This plan's first ``rounds`` rounds followed by ``rest``, a plan that starts where the
        robot stands after them (its posture 0 replaces this plan's posture ``rounds``; its
        terrain, the walls it was planned on, becomes the whole plan's)."""
        if not 0 <= rounds <= self.rounds:
            raise InvalidInputError(f"rounds must be in [0, {self.rounds}] for this plan, got {rounds}")
        keep = np.flatnonzero(np.asarray(self.instant_round) <= rounds)
        changes = {}
        for name in POSTURE_FIELDS:
            head, tail = getattr(self, name)[:rounds], getattr(rest, name)
            changes[name] = head + tail if isinstance(tail, tuple) else np.concatenate([head, tail])
        for name in INSTANT_FIELDS:
            head, tail = getattr(self, name), getattr(rest, name)
            if name == "instant_round":
                tail = tail + rounds
            if isinstance(tail, np.ndarray):
                changes[name] = np.concatenate([head[keep], tail])
            else:
                changes[name] = tuple(head[i] for i in keep) + tuple(tail)
        return dataclasses.replace(self, terrain=rest.terrain, **changes)

    # --- files -----------------------------------------------------------------------

    def to_dict(self) -> dict:
        data = {"format": FORMAT_VERSION}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "status":
                value = str(value)
            elif f.name in ("terrain", "posture_settings", "force_settings"):
                value = value.to_dict()
            elif f.name == "statistics":
                value = dataclasses.asdict(value)
            elif f.name == "params":
                value = {k: (list(v) if isinstance(v, tuple) else v)
                         for k, v in dataclasses.asdict(value).items()}
            elif isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, tuple):
                value = [list(v) if isinstance(v, tuple) else v for v in value]
            data[f.name] = value
        return data

    @classmethod
    def from_dict(cls, data: dict) -> ClimbPlan:
        """A plan from :meth:`to_dict`'s dict (or from the first format's, which kept the settings
        in a ``stats`` dict)."""
        data = dict(data)
        version = data.pop("format", 1)
        if version == 1:
            data = _upgrade_first_format(data)
        elif version != FORMAT_VERSION:
            raise InvalidInputError(f"plan format {version} is newer than this planner's ({FORMAT_VERSION}): "
                                    "update the package")
        values = dict(data)
        values["status"] = Status(data["status"])
        values["terrain"] = Terrain.from_dict(data["terrain"])
        values["params"] = HexapodParams(**{k: (tuple(v) if isinstance(v, list) else v)
                                            for k, v in data["params"].items()})
        values["posture_settings"] = PostureSettings.from_dict(data["posture_settings"])
        values["force_settings"] = ForceSettings.from_dict(data["force_settings"])
        values["statistics"] = PlanStatistics(**data["statistics"])
        for name in POSTURE_FIELDS + INSTANT_FIELDS:
            if name not in _NOT_ARRAYS:
                values[name] = np.asarray(data[name], dtype=_ARRAY_TYPES.get(name, float))
        for name in ("regions", "instant_regions"):
            values[name] = tuple(tuple(v) for v in data[name])
        values["instant_kind"] = tuple(data["instant_kind"])
        return cls(**values)

    def save(self, path: str | Path) -> None:
        """Write the plan as JSON (floats round-trip exactly)."""
        Path(path).write_text(json.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> ClimbPlan:
        """Read a plan written by :meth:`save`."""
        path = Path(path)
        if not path.exists():
            raise InvalidInputError(f"plan file {path} does not exist")
        return cls.from_dict(json.loads(path.read_text()))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ClimbPlan):
            return NotImplemented
        return json.dumps(self.to_dict(), sort_keys=True) == json.dumps(other.to_dict(), sort_keys=True)

    __hash__ = None  # type: ignore[assignment]

    # --- summaries -------------------------------------------------------------------

    def statistics_table(self) -> str:
        """The paper's Table II for this plan, as text."""
        s = self.statistics
        posture_sizes = f"{s.posture_continuous} cont + {s.posture_binary} bin"
        force_sizes = f"{s.force_variables} ({s.n_instants} instants)"
        rows = [("", "solver", "variables", "constraints", "T-solve"),
                (f"Posture planner ({(s.posture_method or 'micp').upper()}, {self.rounds} rounds)",
                 s.posture_solver, posture_sizes, s.posture_constraints, f"{1e3 * s.posture_time:.1f} ms"),
                ("Force planner", "clarabel", force_sizes, s.force_constraints,
                 f"{1e3 * s.force_time:.1f} ms"),
                ("Total", "", "", "", f"{1e3 * s.total_time:.1f} ms")]
        lines = [f"{a:<34}{b:>9}{c:>24}{d:>13}{e:>12}" for a, b, c, d, e in rows]
        if self.n_instants and np.any(self.instant_found):
            found = self.instant_found
            lines.append(f"lowest S_mu {self.s_mu[found].min():.2f}, lowest S_tau "
                         f"{self.s_tau[found].min():.2f} over {found.sum()} of {self.n_instants} instants")
        lines.append(f"status: {self.status}" + (f": {self.reason}" if self.reason else ""))
        return "\n".join(lines)


def _upgrade_first_format(data: dict) -> dict:
    """The first JSON format (settings partly in ``stats``, ``interleaved`` and ``s_mu_target`` as
    fields) in today's keys; what it did not store takes today's defaults."""
    data = dict(data)
    stats = dict(data.pop("stats", {}))
    posture = PostureSettings(interleaved=bool(data.pop("interleaved", False)),
                              method=stats.get("posture_method", "micp"),
                              solver=stats.get("posture_solver", "scip") or "scip")
    force = ForceSettings(s_mu=data.pop("s_mu_target"), normal_weight=stats.get("normal_weight", 0.1),
                          min_s_tau=stats.get("min_s_tau", 1.0))
    data["posture_settings"], data["force_settings"] = posture.to_dict(), force.to_dict()
    data["payload"] = float(stats.get("payload", 0.0))
    names = {f.name for f in dataclasses.fields(PlanStatistics)}
    data["statistics"] = {k: v for k, v in stats.items() if k in names}
    return data


def _empty(n: int) -> dict:
    shapes = {"instant_round": (n,), "instant_leg": (n,), "instant_com": (n, 3), "instant_rpy": (n, 3),
              "instant_toes": (n, N_LEGS, 3), "in_stance": (n, N_LEGS), "joint_angles": (n, N_LEGS, 3),
              "normals": (n, N_LEGS, 3), "mu": (n, N_LEGS), "forces": (n, N_LEGS, 3),
              "torques": (n, N_LEGS, 3), "joint_targets": (n, N_LEGS, 3), "s_mu": (n,), "s_tau": (n,),
              "mu_c_per_leg": (n, N_LEGS), "tau_c_per_leg": (n, N_LEGS), "instant_found": (n,)}
    return {name: np.zeros(shape, _ARRAY_TYPES.get(name, float)) for name, shape in shapes.items()}


def plan_climb(terrain: Terrain, rounds: int, *, hexapod: Hexapod | None = None,
               posture: PostureSettings | None = None, force: ForceSettings | None = None,
               leg_order=DEFAULT_LEG_ORDER, payload: float = 0.0, progress: bool = False) -> ClimbPlan:
    """Plan a climb of ``rounds`` rounds on ``terrain`` with the paper's two-step planner.

    Args:
        terrain: the walls, start and goal.
        rounds: M, the number of postures to plan after the start.
        hexapod: the robot (default parameters when None).
        posture: the posture planner's settings (its defaults when None).
        force: the force planner's settings (its defaults when None).
        leg_order: the order the legs step in within a round.
        payload: extra mass at the centre of mass [kg].
        progress: show a progress bar over the instants.

    Returns:
        A :class:`ClimbPlan`; a failure is a plan with its status and reason, not an exception.
    """
    if not isinstance(terrain, Terrain):
        raise InvalidInputError(f"terrain must be a planner.Terrain, got {type(terrain).__name__}")
    start = time.perf_counter()
    hexapod = hexapod if hexapod is not None else Hexapod()
    posture_planner = PosturePlanner(hexapod.params, posture)
    force_planner = ForcePlanner(hexapod, force)
    postures = posture_planner.plan(terrain, rounds)
    statistics = PlanStatistics.of_posture(postures)
    if not postures.found:
        plan = _plan_forces(terrain, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, N_LEGS, 3)), (),
                            hexapod, force_planner, posture_planner.settings, leg_order, payload, progress,
                            statistics, failure=f"posture planner: {postures.reason}")
    else:
        plan = _plan_forces(terrain, postures.com, postures.rpy, postures.toes, postures.regions, hexapod,
                            force_planner, posture_planner.settings, leg_order, payload, progress, statistics)
    total = time.perf_counter() - start
    return dataclasses.replace(plan, statistics=plan.statistics.replace(total_time=total))


def replan_forces(plan: ClimbPlan, terrain: Terrain | None = None, force: ForceSettings | None = None,
                  payload: float | None = None, progress: bool = False) -> ClimbPlan:
    """The force stage again on ``plan``'s postures, e.g. with another friction coefficient.

    The postures (and so the gait's instants and IK) stay; ``terrain`` (same regions, other mu),
    the force settings ``force`` and ``payload`` default to the plan's own, so that with none given
    the same problem is solved again.
    """
    terrain = terrain if terrain is not None else plan.terrain
    hexapod = Hexapod(plan.params)
    force_planner = ForcePlanner(hexapod, force if force is not None else plan.force_settings)
    payload = plan.payload if payload is None else payload
    posture_statistics = {k: getattr(plan.statistics, k) for k in
                          ("posture_method", "posture_solver", "posture_status", "posture_continuous",
                           "posture_binary", "posture_constraints", "posture_time", "posture_gap",
                           "posture_cost")}
    statistics = PlanStatistics(**posture_statistics)
    start = time.perf_counter()
    if plan.rounds == 0:
        return _plan_forces(terrain, plan.com, plan.rpy, plan.toes, (), hexapod, force_planner,
                            plan.posture_settings, DEFAULT_LEG_ORDER, payload, progress, statistics,
                            failure=plan.reason)
    result = _plan_forces(terrain, plan.com, plan.rpy, plan.toes, plan.regions, hexapod, force_planner,
                          plan.posture_settings, leg_order(plan), payload, progress, statistics)
    total = statistics.posture_time + time.perf_counter() - start
    return dataclasses.replace(result, statistics=result.statistics.replace(total_time=total))


@dataclass(frozen=True)
class Replan:
    """What :func:`replan_remaining` came to.

    Attributes:
        plan: the whole climb with its remaining rounds re-planned, or None when the re-plan failed.
        status: the posture planner's status, or the force stage's when the postures were found.
        reason: why it failed or what limited it ("" when optimal).
        rounds: the rounds re-planned.
        warm: whether the current plan's regions seeded the search.
        posture_time, force_time, total_time: wall times [s] of the postures, the forces at the
            remaining instants, the whole call.
        nodes: relaxations the branch-and-bound solved.
        gap: the postures' proven relative optimality gap (inf when none were found).
    """

    plan: ClimbPlan | None
    status: Status
    reason: str
    rounds: int
    warm: bool
    posture_time: float
    force_time: float
    total_time: float
    nodes: int
    gap: float = float("inf")

    @property
    def found(self) -> bool:
        return self.plan is not None


def replan_remaining(plan: ClimbPlan, done: int, start: StartPosture, *, terrain: Terrain | None = None,
                     payload: float | None = None, warm: bool = True, time_limit: float | None = None,
                     solver: str = "bnb", hexapod: Hexapod | None = None) -> Replan:
    """The rounds after the first ``done`` planned again from ``start`` (where the robot stands now).

    Postures (the plan's posture settings with ``solver``, the current plan's regions as the first
    incumbent when ``warm``), then the gait instants and the forces at each (the plan's force
    settings), spliced after the executed rounds (:meth:`ClimbPlan.spliced`): the schedule keeps its
    length, and the last posture aims where the current plan ends. ``terrain`` (default the plan's)
    is the walls as they are now; ``payload`` defaults to the plan's.
    A failure (no postures, a toe out of reach, no safe forces at an instant) is a :class:`Replan`
    without a plan, with the reason.
    """
    began = time.perf_counter()
    if not isinstance(plan, ClimbPlan) or not plan.found:
        raise InvalidInputError("replan_remaining needs a found ClimbPlan")
    if not 1 <= done < plan.rounds:
        raise InvalidInputError(f"done must be in [1, {plan.rounds - 1}] (rounds executed), got {done}")
    terrain = terrain if terrain is not None else plan.terrain
    hexapod = hexapod if hexapod is not None else Hexapod(plan.params)
    settings = plan.posture_settings.replace(solver=solver)
    if time_limit is not None:
        settings = settings.replace(time_limit=time_limit)
    rounds = plan.rounds - done
    # The remaining rounds aim where the current plan ends (a plan cut short ends before the goal).
    aim = Terrain(terrain.name, terrain.regions, terrain.boxes, terrain.start_com, plan.com[-1], plan.rpy[-1])
    seed = None
    if warm:
        seed = given_plan(np.vstack([start.com, plan.com[done + 1:]]),
                          np.vstack([start.rpy, plan.rpy[done + 1:]]),
                          np.concatenate([start.toes[None], plan.toes[done + 1:]]),
                          (start.regions,) + tuple(plan.regions[done + 1:]), plan.toes[-1])
    postures = PosturePlanner(hexapod.params, settings).plan(aim, rounds, warm_start=seed, start=start)

    def failed(status, reason: str, force_time: float = 0.0) -> Replan:
        return Replan(None, Status(status), reason, rounds, warm, postures.solve_time, force_time,
                      time.perf_counter() - began, postures.nodes, postures.gap)

    if not postures.found:
        return failed(postures.status, f"posture planner: {postures.reason}")
    payload = plan.payload if payload is None else payload
    rest = _plan_forces(terrain, postures.com, postures.rpy, postures.toes, postures.regions, hexapod,
                        ForcePlanner(hexapod, plan.force_settings), settings, leg_order(plan), payload, False,
                        PlanStatistics.of_posture(postures))
    force_time = time.perf_counter() - began - postures.solve_time
    if not rest.found:
        return failed(rest.status, rest.reason, force_time)
    return Replan(plan.spliced(done, rest), postures.status, postures.reason, rounds, warm,
                  postures.solve_time, force_time, time.perf_counter() - began, postures.nodes, postures.gap)


def leg_order(plan: ClimbPlan) -> tuple[int, ...]:
    """The order the plan's legs step in (its first round's lift instants)."""
    first_round_lifts = (plan.instant_round == 1) & (np.array(plan.instant_kind) == "lift")
    return tuple(int(leg) for leg in plan.instant_leg[first_round_lifts])


def _plan_forces(terrain: Terrain, com: np.ndarray, rpy: np.ndarray, toes: np.ndarray, regions,
                 hexapod: Hexapod, force_planner: ForcePlanner, posture: PostureSettings, leg_order,
                 payload: float, progress: bool, statistics: PlanStatistics, failure: str = "") -> ClimbPlan:
    """The force planner at every gait instant of the given postures (constraints E-K)."""
    common = dict(terrain=terrain, params=hexapod.params, posture_settings=posture,
                  force_settings=force_planner.settings, payload=float(payload), com=com, rpy=rpy, toes=toes,
                  regions=tuple(tuple(r) for r in regions))
    if failure:
        return ClimbPlan(Status.KINEMATIC_FAILURE, failure, **common, instant_kind=(), instant_regions=(),
                         **_empty(0), statistics=statistics)
    instants = gait_instants(com, rpy, toes, regions, posture.interleaved, leg_order)
    arrays = _empty(len(instants))
    failures: list[tuple[Status, str]] = []
    force_time, force_variables, force_constraints = 0.0, 0, 0
    for k, instant in enumerate(tqdm(instants, desc="force planner", disable=not progress)):
        arrays["instant_round"][k], arrays["instant_leg"][k] = instant.round, instant.leg
        arrays["instant_com"][k], arrays["instant_rpy"][k] = instant.com, instant.rpy
        arrays["instant_toes"][k], arrays["in_stance"][k] = instant.toes, instant.in_stance
        try:
            stance = instant.stance(hexapod, terrain, payload)
        except UnreachableError as err:
            failures.append((Status.KINEMATIC_FAILURE, f"{instant.label}: {err}"))
            continue
        arrays["joint_angles"][k], arrays["normals"][k], arrays["mu"][k] = (
            stance.joint_angles, stance.normals, stance.mu)
        result = force_planner.solve(stance)
        force_time += result.solve_time
        force_variables += result.n_variables
        force_constraints += result.n_constraints
        arrays["joint_targets"][k] = result.joint_targets
        if not result.found:
            failures.append((Status.FORCE_FAILURE, f"{instant.label}: {result.reason}"))
            continue
        arrays["instant_found"][k] = True
        arrays["forces"][k], arrays["torques"][k] = result.forces, result.torques
        arrays["s_mu"][k], arrays["s_tau"][k] = result.s_mu, result.s_tau
        arrays["mu_c_per_leg"][k], arrays["tau_c_per_leg"][k] = result.mu_c_per_leg, result.tau_c_per_leg
    statistics = statistics.replace(force_variables=force_variables, force_constraints=force_constraints,
                                    force_time=force_time, n_instants=len(instants))
    status, reason = Status.SUCCESS, ""
    if failures:
        kinds = {kind for kind, _ in failures}
        status = Status.KINEMATIC_FAILURE if Status.KINEMATIC_FAILURE in kinds else Status.FORCE_FAILURE
        reason = f"{len(failures)} of {len(instants)} instants failed; first: {failures[0][1]}"
    return ClimbPlan(status, reason, **common, instant_kind=tuple(i.kind for i in instants),
                     instant_regions=tuple(i.regions for i in instants), **arrays, statistics=statistics)
