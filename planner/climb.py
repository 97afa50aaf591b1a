"""The two-step planner end to end: posture plan, then the force planner at every gait instant.

``plan_climb`` runs the posture planner (section IV-A), expands its postures into the gait's
critical instants (:mod:`planner.gait`), evaluates IK and the limb stiffness algebraically
(constraints E, F) and solves the force SOCP at each instant (section IV-B). The
:class:`ClimbPlan` it returns holds everything downstream code needs (the simulator executes it,
the plots draw it) and the statistics of the paper's Table II; it saves to and loads from JSON.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from planner.errors import InvalidInputError, UnreachableError
from planner.force import ForcePlanner
from planner.gait import DEFAULT_LEG_ORDER, gait_instants
from planner.posture import PosturePlanner
from planner.robot import N_LEGS, Hexapod, HexapodParams
from planner.socp import ContactRows
from planner.terrain import Terrain

STATUSES = ("success", "kinematic_failure", "force_failure")

_ARRAYS = ("com", "rpy", "toes", "instant_round", "instant_leg", "instant_com", "instant_rpy",
           "instant_toes", "in_stance", "joint_angles", "normals", "mu", "forces", "torques",
           "joint_targets", "s_mu", "s_tau", "mu_c_per_leg", "tau_c_per_leg", "instant_found")


@dataclass(frozen=True, eq=False)
class ClimbPlan:
    """A planned climb: postures, gait instants and the forces at each (N instants, M rounds).

    Attributes:
        status: ``"success"``, ``"kinematic_failure"`` (no posture plan, or a toe out of reach at
            an instant) or ``"force_failure"`` (no forces with S_mu, S_tau >= 1 at an instant).
        reason: why not a success ("" when it is).
        terrain: the walls it was planned on.
        params: the robot it was planned for.
        interleaved: the gait order (see :mod:`planner.gait`).
        s_mu_target: the friction safety factor the force planner imposed.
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
        stats: the Table II figures (sizes and solve times [s]) and the settings used.
    """

    status: str
    reason: str
    terrain: Terrain
    params: HexapodParams
    interleaved: bool
    s_mu_target: float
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
    stats: dict = field(default_factory=dict)

    @property
    def found(self) -> bool:
        """Whether the whole climb was planned (postures and forces at every instant)."""
        return self.status == "success"

    @property
    def rounds(self) -> int:
        return max(len(self.com) - 1, 0)

    @property
    def n_instants(self) -> int:
        return len(self.instant_kind)

    # --- files -----------------------------------------------------------------------

    def to_dict(self) -> dict:
        data = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "terrain":
                value = value.to_dict()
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
        values = dict(data)
        values["terrain"] = Terrain.from_dict(data["terrain"])
        values["params"] = HexapodParams(**{k: (tuple(v) if isinstance(v, list) else v)
                                            for k, v in data["params"].items()})
        for name in _ARRAYS:
            values[name] = np.asarray(data[name], dtype=bool if name in ("in_stance", "instant_found")
                                      else int if name in ("instant_round", "instant_leg") else float)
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
        s = self.stats
        posture_sizes = f"{s.get('posture_continuous', 0)} cont + {s.get('posture_binary', 0)} bin"
        force_sizes = f"{s.get('force_variables', 0)} ({self.n_instants} instants)"
        rows = [("", "solver", "variables", "constraints", "T-solve"),
                (f"Posture planner ({s.get('posture_method', 'micp').upper()}, {self.rounds} rounds)",
                 s.get("posture_solver", ""), posture_sizes, s.get("posture_constraints", 0),
                 f"{1e3 * s.get('posture_time', 0.0):.1f} ms"),
                ("Force planner", "clarabel", force_sizes, s.get("force_constraints", 0),
                 f"{1e3 * s.get('force_time', 0.0):.1f} ms"),
                ("Total", "", "", "", f"{1e3 * s.get('total_time', 0.0):.1f} ms")]
        lines = [f"{a:<34}{b:>9}{c:>24}{d:>13}{e:>12}" for a, b, c, d, e in rows]
        if self.n_instants and np.any(self.instant_found):
            found = self.instant_found
            lines.append(f"lowest S_mu {self.s_mu[found].min():.2f}, lowest S_tau "
                         f"{self.s_tau[found].min():.2f} over {found.sum()} of {self.n_instants} instants")
        lines.append(f"status: {self.status}" + (f": {self.reason}" if self.reason else ""))
        return "\n".join(lines)


def _empty(n: int) -> dict:
    return dict(instant_round=np.zeros(n, int), instant_leg=np.zeros(n, int), instant_com=np.zeros((n, 3)),
                instant_rpy=np.zeros((n, 3)), instant_toes=np.zeros((n, N_LEGS, 3)),
                in_stance=np.zeros((n, N_LEGS), bool), joint_angles=np.zeros((n, N_LEGS, 3)),
                normals=np.zeros((n, N_LEGS, 3)), mu=np.zeros((n, N_LEGS)),
                forces=np.zeros((n, N_LEGS, 3)), torques=np.zeros((n, N_LEGS, 3)),
                joint_targets=np.zeros((n, N_LEGS, 3)), s_mu=np.zeros(n), s_tau=np.zeros(n),
                mu_c_per_leg=np.zeros((n, N_LEGS)), tau_c_per_leg=np.zeros((n, N_LEGS)),
                instant_found=np.zeros(n, bool))


def plan_climb(terrain: Terrain, rounds: int, *, hexapod: Hexapod | None = None,
               posture_planner: PosturePlanner | None = None, force_planner: ForcePlanner | None = None,
               method: str = "micp", solver: str = "scip", rel_gap: float = 1e-4, time_limit: float = 60.0,
               leg_order=DEFAULT_LEG_ORDER, payload: float = 0.0, progress: bool = False) -> ClimbPlan:
    """Plan a climb of ``rounds`` rounds on ``terrain`` with the paper's two-step planner.

    Args:
        terrain: the walls, start and goal.
        rounds: M, the number of postures to plan after the start.
        hexapod: the robot (default parameters when None).
        posture_planner: the posture planner (built for the robot when None).
        force_planner: the force planner (built for the robot when None).
        method, solver, rel_gap, time_limit: passed to :meth:`PosturePlanner.plan`.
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
    posture_planner = posture_planner if posture_planner is not None else PosturePlanner(hexapod.params)
    force_planner = force_planner if force_planner is not None else ForcePlanner(hexapod)
    posture = posture_planner.plan(terrain, rounds, method=method, solver=solver, rel_gap=rel_gap,
                                   time_limit=time_limit)
    stats = {"posture_method": method, "posture_solver": posture.solver,
             "posture_continuous": posture.n_continuous, "posture_binary": posture.n_binary,
             "posture_variables": posture.n_continuous + posture.n_binary,
             "posture_constraints": posture.n_constraints, "posture_time": posture.solve_time,
             "posture_gap": posture.gap, "posture_status": posture.status, "posture_cost": posture.cost}
    if not posture.found:
        stats.update(total_time=time.perf_counter() - start)
        return _plan_forces(terrain, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, N_LEGS, 3)), (),
                            hexapod, force_planner, posture_planner.interleaved, leg_order, payload,
                            progress, stats, failure=f"posture planner: {posture.reason}")
    plan = _plan_forces(terrain, posture.com, posture.rpy, posture.toes, posture.regions, hexapod,
                        force_planner, posture_planner.interleaved, leg_order, payload, progress, stats)
    plan.stats["total_time"] = time.perf_counter() - start
    return plan


def replan_forces(plan: ClimbPlan, terrain: Terrain | None = None, force_planner: ForcePlanner | None = None,
                  payload: float | None = None, progress: bool = False) -> ClimbPlan:
    """The force stage again on ``plan``'s postures, e.g. with another friction coefficient.

    The postures (and so the gait's instants and IK) stay; ``terrain`` (same regions, other mu),
    ``force_planner`` and ``payload`` default to the plan's own.
    """
    terrain = terrain if terrain is not None else plan.terrain
    hexapod = Hexapod(plan.params)
    if force_planner is None:
        force_planner = ForcePlanner(hexapod, s_mu=plan.s_mu_target,
                                     normal_weight=plan.stats["normal_weight"],
                                     min_s_tau=plan.stats["min_s_tau"])
    payload = plan.stats.get("payload", 0.0) if payload is None else payload
    keep = ("posture_method", "posture_solver", "posture_continuous", "posture_binary", "posture_variables",
            "posture_constraints", "posture_time", "posture_gap", "posture_status", "posture_cost")
    stats = {k: plan.stats[k] for k in keep if k in plan.stats}
    start = time.perf_counter()
    if plan.rounds == 0:
        return _plan_forces(terrain, plan.com, plan.rpy, plan.toes, (), hexapod, force_planner,
                            plan.interleaved, DEFAULT_LEG_ORDER, payload, progress, stats,
                            failure=plan.reason)
    first_round_lifts = (plan.instant_round == 1) & (np.array(plan.instant_kind) == "lift")
    order = tuple(int(leg) for leg in plan.instant_leg[first_round_lifts])
    result = _plan_forces(terrain, plan.com, plan.rpy, plan.toes, plan.regions, hexapod, force_planner,
                          plan.interleaved, order, payload, progress, stats)
    result.stats["total_time"] = stats.get("posture_time", 0.0) + time.perf_counter() - start
    return result


def _plan_forces(terrain: Terrain, com: np.ndarray, rpy: np.ndarray, toes: np.ndarray, regions,
                 hexapod: Hexapod, force_planner: ForcePlanner, interleaved: bool, leg_order, payload: float,
                 progress: bool, stats: dict, failure: str = "") -> ClimbPlan:
    """The force planner at every gait instant of the given postures (constraints E-K)."""
    stats = dict(stats, normal_weight=force_planner.normal_weight, min_s_tau=force_planner.min_s_tau,
                 payload=payload)
    common = dict(terrain=terrain, params=hexapod.params, interleaved=interleaved,
                  s_mu_target=force_planner.s_mu, com=com, rpy=rpy, toes=toes,
                  regions=tuple(tuple(r) for r in regions))
    if failure:
        stats.update(force_variables=0, force_constraints=0, force_time=0.0, n_instants=0)
        return ClimbPlan("kinematic_failure", failure, **common, instant_kind=(), instant_regions=(),
                         **_empty(0), stats=stats)
    instants = gait_instants(com, rpy, toes, regions, interleaved, leg_order)
    arrays = _empty(len(instants))
    failures: list[tuple[str, str]] = []
    force_time, force_variables, force_constraints = 0.0, 0, 0
    for k, instant in enumerate(tqdm(instants, desc="force planner", disable=not progress)):
        arrays["instant_round"][k], arrays["instant_leg"][k] = instant.round, instant.leg
        arrays["instant_com"][k], arrays["instant_rpy"][k] = instant.com, instant.rpy
        arrays["instant_toes"][k], arrays["in_stance"][k] = instant.toes, instant.in_stance
        try:
            stance = instant.stance(hexapod, terrain, payload)
        except UnreachableError as err:
            failures.append(("kinematic_failure", f"{instant.label}: {err}"))
            continue
        arrays["joint_angles"][k], arrays["normals"][k], arrays["mu"][k] = (
            stance.joint_angles, stance.normals, stance.mu)
        result = force_planner.solve(stance)
        rows = ContactRows(len(stance.legs), extra_cols=1, extra_rows=1)
        force_time += result.solve_time
        force_variables += rows.nx
        force_constraints += rows.m
        arrays["joint_targets"][k] = result.joint_targets
        if not result.found:
            failures.append(("force_failure", f"{instant.label}: {result.reason}"))
            continue
        arrays["instant_found"][k] = True
        arrays["forces"][k], arrays["torques"][k] = result.forces, result.torques
        arrays["s_mu"][k], arrays["s_tau"][k] = result.s_mu, result.s_tau
        legs = stance.legs
        local = result.forces_local[legs]
        arrays["mu_c_per_leg"][k, legs] = np.hypot(local[:, 1], local[:, 2]) / local[:, 0]
        arrays["tau_c_per_leg"][k] = np.abs(result.torques).max(axis=1)
    stats.update(force_variables=force_variables, force_constraints=force_constraints,
                 force_time=force_time, n_instants=len(instants))
    status, reason = "success", ""
    if failures:
        kinds = {kind for kind, _ in failures}
        status = "kinematic_failure" if "kinematic_failure" in kinds else "force_failure"
        reason = f"{len(failures)} of {len(instants)} instants failed; first: {failures[0][1]}"
    return ClimbPlan(status, reason, **common, instant_kind=tuple(i.kind for i in instants),
                     instant_regions=tuple(i.regions for i in instants), **arrays, stats=stats)
