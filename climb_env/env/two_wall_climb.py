"""``TwoWallClimb-v0``: the hexapod braced between two walls in PyBullet, climbing a planned gait.

The environment executes a :class:`~planner.ClimbPlan` with a :class:`~climb_env.gait.GaitController`
on a fixed schedule; the agent chooses the **contact forces** the stance toes should exert, which
the controller turns into servo targets through the stiffness model. The planner's own choice is
:meth:`TwoWallClimbEnv.expert_action`. Every weight, threshold and range is a field of
:class:`~climb_env.env.EnvSettings` and a keyword of the constructor.

Action, Box(-1, 1, (18,), float32): the desired force of the wall on each toe in its contact frame,
leg-major, mapped onto ``normal_force_range`` and ``± tangent_force_max``
(:mod:`climb_env.env.actions`). A lifted leg's entries are ignored.

Observation, Box(float32, (86,)), in this order:

====  =====  =================================================================================
 at   size   what
====  =====  =================================================================================
  0     3    body position minus the plan's body position at this step, world frame [m]
  3     3    body orientation error, the vector part of ``R_plan^T R`` (≈ rotation vector) [rad]
  6     3    body linear velocity, world frame [m/s]
  9     3    body angular velocity, world frame [rad/s]
 12    18    joint angles, leg-major (coxa, femur, tibia) [rad]
 30    18    joint velocities [rad/s]
 48    18    measured contact force on each toe in its contact frame (n, t1, t2), in robot weights
 66     6    toe contact flags (1: touching a wall)
 72     6    stance mask (1: the leg's action entries are used)
 78     1    progress through the schedule, 0..1
 79     7    phase one-hot: unload, retract, move, approach, preload, push, settle
====  =====  =================================================================================

Reward per step (:mod:`climb_env.env.rewards`): ``reward_progress`` (``progress_reward`` times the
advance of the measured body along the plan's COM path, as a fraction of it) plus the penalties
``reward_slip`` (motion of the loaded stance toes, ``slip_penalty``), ``reward_torque`` (servo
torques above ``torque_soft_limit`` of the limit, ``torque_penalty``) and ``reward_effort`` (squared
action, ``effort_penalty``); each term is in ``info``. ``info["cost"]`` is 1.0 on a step with a
safety violation (a loaded stance toe moving more than ``slip_cost`` this step, a servo at its
torque limit, or measured S_mu < 1 over the loaded stance toes), else 0.0; ``info["energy"]`` is
the servos' mechanical work in the step (``sum |tau dq|`` over the joints) [J]. The episode terminates
when the robot falls (body ``max_drop`` below plan, tilted more than ``max_tilt``, a loaded stance
toe slid more than ``max_slip`` since it was loaded, no servo targets, or a non-finite physics
state) with ``info["termination_reason"]``, or when the plan is complete
(``info["is_success"] = True``).
"""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from climb_env.env.action_modes import InternalForces, action_size, bounded
from climb_env.env.actions import ActionMapping
from climb_env.env.payload_estimate import PayloadEstimator
from climb_env.env.rewards import (
    ComPath,
    effort_term,
    loaded_legs,
    measured_safety_factors,
    progress_term,
    slip_term,
    step_cost,
    termination_reason,
    tilt_angle,
    torque_excess,
    torque_term,
)
from climb_env.env.servo_gain_estimate import ServoGainEstimator
from climb_env.env.settings import KNOWLEDGE, EnvSettings
from climb_env.env.slip import SlipTracker
from climb_env.errors import InvalidValueError
from climb_env.gait import (
    PHASES,
    Command,
    ForceTracking,
    GaitController,
    MeasuredFootholds,
    TurnFilter,
    executed_plan,
)
from climb_env.plan_store import make_plan, shipped_plan
from climb_env.sim import NO_DISPLAY, ClimbSim, Readout, display_available
from planner import (
    N_LEGS,
    ClimbPlan,
    ForcePlanner,
    ForceProjector,
    Hexapod,
    Stance,
    StanceMatrices,
    StartPosture,
    Status,
    Terrain,
    UnreachableError,
    contact_frames,
    replan_forces,
    replan_remaining,
    rpy_from_rotation,
    unit_normals,
    wall_of,
)

OBS_SIZE = 86
"""Length of the observation (the table of the module docstring)."""
REWARD_TERMS = ("reward_progress", "reward_slip", "reward_torque", "reward_effort")
"""The ``info`` keys of the reward's terms, whose sum is the reward."""
_PHASE_ONE_HOT = dict(zip(PHASES, np.eye(len(PHASES))))


def _row_norms(rows: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", rows, rows))


class TwoWallClimbEnv(gym.Env):
    """The climbing environment; see the module docstring and the README for the spaces.

    Args:
        scenario: a built-in scenario name of :mod:`planner.scenarios` (its shipped plan is used)
            or a :class:`~planner.Terrain` (planned now: seconds with the default branch-and-bound).
        plan: an explicit plan to execute (its terrain is simulated); overrides ``scenario``.
        rounds: rounds to plan for a custom terrain (default: the fewest the step bounds allow).
        render_mode: None, ``"rgb_array"`` or ``"human"`` (a PyBullet GUI window).
        settings: the settings to start from (default :class:`EnvSettings()`).
        **changes: fields of :class:`EnvSettings` to change, e.g. ``mu=0.8``, ``randomize=True``,
            ``slip_penalty=50.0``; an unknown name raises ``TypeError`` listing the valid ones.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, scenario: str | Terrain = "steps", *, plan: ClimbPlan | None = None,
                 rounds: int | None = None, render_mode: str | None = None,
                 settings: EnvSettings | None = None, **changes) -> None:
        if render_mode not in (None, "rgb_array", "human"):
            raise InvalidValueError("render_mode", render_mode, "be None, 'rgb_array' or 'human'")
        if render_mode == "human" and not display_available():
            raise InvalidValueError("render_mode", render_mode, "be None or 'rgb_array' without a display",
                                    message=NO_DISPLAY)
        self.settings = settings = (settings if settings is not None else EnvSettings()).replace(**changes)
        """The environment's settings, validated (one frozen value)."""
        self.render_mode = render_mode
        self.plan = plan = self._loaded_plan(self._plan(scenario, plan, rounds), settings)
        """The climb the environment executes: the planner's postures, their forces planned with
        every stance toe between ``expert_min_normal_force`` and ``expert_max_normal_force`` where
        such forces are safe (:attr:`planner.ForceSettings.preferred_normal_force`)."""
        self.hexapod = Hexapod(plan.params)
        self.terrain = plan.terrain if settings.mu is None else plan.terrain.with_mu(settings.mu)
        """The walls simulated when nothing is randomised."""
        within_box = dataclasses.replace(plan.force_settings, max_normal_force=settings.normal_force_range[1],
                                         max_tangent_force=settings.tangent_force_max)
        loaded = within_box.preferred()
        self.expert_planners = tuple(ForcePlanner(self.hexapod, force) for force in dict.fromkeys(
            (loaded, dataclasses.replace(within_box, preferred_normal_force=None))))
        """The expert's force planners: the plan's force problem within the action's box, first with
        every stance toe's normal force in the plan's band, then (where that is infeasible) without."""
        self.expert_projector = ForceProjector(self.hexapod, settings.projection_solver)
        """The expert's projection onto those planners' feasible sets (its own: a shared one's
        re-used problems make the last bits of a solution depend on what it solved before)."""
        self.sim = ClimbSim(self.terrain, plan.params,
                            time_step=1.0 / (settings.control_hz * settings.substeps),
                            substeps=settings.substeps, solver_iterations=settings.solver_iterations,
                            friction_anchor=settings.friction_anchor, gui=render_mode == "human")
        # Only the modes this machine can show: Gymnasium's check_env makes the environment in each.
        modes = [m for m in self.metadata["render_modes"] if m != "human" or display_available()]
        self.metadata = {**self.metadata, "render_modes": modes,
                         "render_fps": int(round(settings.control_hz))}
        self._controllers: dict[float, GaitController] = {}
        self.controller = self._controller(0.0)
        """The gait executor of the current episode (its footholds follow a randomised gap)."""
        self.current_plan = plan
        """The plan being executed, in the planner's coordinates: :attr:`plan` until a re-plan
        (``replan="round"``) splices in new rounds."""
        self.replans: list[dict] = []
        """This episode's re-plans, each as ``info["replan"]`` reported it."""
        first_lifts = [k for k in range(1, plan.n_instants)
                       if plan.instant_round[k] != plan.instant_round[k - 1]]
        self._round_starts = {self.controller.instant_start(k): int(plan.instant_round[k]) - 1
                              for k in first_lifts}
        self._walls = self.terrain   # the walls as the environment knows them (set_walls moves them)
        self.action_mapping = ActionMapping(settings.normal_force_range, settings.tangent_force_max)
        self._action_size = action_size(settings.action_mode)
        self.action_space = spaces.Box(-1.0, 1.0, (self._action_size,), np.float32)
        self._internal = InternalForces(self.controller.plan)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
        self._path = ComPath(plan.com)
        # The episode, set by reset() and advanced by step().
        self._step = 0                       # control steps executed
        self._command: Command | None = None  # the command last executed (the first after reset)
        self._mu = np.full(N_LEGS, 1.0)      # the walls' friction at the toes
        self._payload = plan.payload         # carried by the body [kg]
        self._nominal_mu, self._nominal_payload = self._mu, self._payload  # the made walls' and the plan's
        self._drawn: dict[str, float | None] = {}
        self._readout: Readout | None = None  # the simulator after the last step
        self._stance_cache: dict[str, tuple] = {}  # per knowledge: ((readout, step, controller), stance)
        self._command_normals: tuple | None = None  # (footholds' key, unit normals, contact frames)
        self._normal = [0.0] * N_LEGS        # |normal force| per toe [N], plain floats
        self._tangential = [0.0] * N_LEGS    # |friction force| per toe [N]
        self._progress = 0.0                 # along the planned COM path, 0..1
        self._slip = SlipTracker()
        self._footholds = MeasuredFootholds(settings.slip_load)
        self._tracking = ForceTracking(settings.force_tracking_gain, settings.force_tracking_limit)
        self._payload_estimate = PayloadEstimator(plan.params.mass, plan.params.gravity,
                                                  1.0 / settings.control_hz, settings.payload_estimate_time)
        self._turn = (TurnFilter(settings.swing_turn_time_constant, 1.0 / settings.control_hz)
                      if settings.swing_rotation_correction else None)
        params = plan.params
        self._servo_gains = (ServoGainEstimator(params.joint_stiffness, params.joint_damping, params.tau_max,
                                                1.0 / settings.control_hz, settings.servo_gain_estimate_time)
                             if settings.estimate_servo_gains else None)

    @staticmethod
    def _loaded_plan(plan: ClimbPlan, settings: EnvSettings) -> ClimbPlan:
        """``plan`` with its forces planned again within the expert's band of normal forces (the
        same postures; the plan itself where it already has that band)."""
        band = (settings.expert_min_normal_force, settings.expert_max_normal_force)
        if plan.force_settings.preferred_normal_force == band:
            return plan
        banded = dataclasses.replace(plan.force_settings, preferred_normal_force=band)
        return replan_forces(plan, force=banded)

    @staticmethod
    def _plan(scenario, plan: ClimbPlan | None, rounds: int | None) -> ClimbPlan:
        if plan is None:
            if isinstance(scenario, Terrain):
                plan = make_plan(scenario, rounds)
            elif isinstance(scenario, str):
                plan = shipped_plan(scenario)
            else:
                raise TypeError(f"scenario must be a built-in name or a planner.Terrain, got "
                                f"{type(scenario).__name__}")
        if not isinstance(plan, ClimbPlan):
            raise TypeError(f"plan must be a planner.ClimbPlan, got {type(plan).__name__}")
        if not plan.found:
            raise InvalidValueError("plan", plan.status, "be a plan the planner found", message=(
                f"cannot execute the plan for {plan.terrain.name!r}: {plan.status}: {plan.reason}; "
                "choose other rounds, walls or friction"))
        return plan

    # --- episode set-up -------------------------------------------------------------------

    def _controller(self, widen: float) -> GaitController:
        key = round(widen, 9)
        if key not in self._controllers:
            if len(self._controllers) > 8:  # randomised gaps: keep the nominal one and a few more
                self._controllers = {k: v for k, v in self._controllers.items() if k == 0.0}
            self._controllers[key] = self._executor(self.plan, widen)
        return self._controllers[key]

    def _executor(self, plan: ClimbPlan, widen: float) -> GaitController:
        """The gait executor of ``plan`` on walls ``widen`` [m] farther apart, with the settings'."""
        return GaitController(executed_plan(plan, widen, self.settings.foothold_margin), self.hexapod,
                              self.sim.control_dt, self.settings.timing, self.settings.gravity_compensation)

    def _draw(self, bounds) -> float | None:
        return None if bounds is None else float(self.np_random.uniform(*bounds))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rand = self.settings.randomize
        mu, payload = self._draw(rand.mu), self._draw(rand.payload)
        scale, gap = self._draw(rand.stiffness_scale), self._draw(rand.wall_gap)
        widen = 0.0 if gap is None else gap / 2
        if mu is not None:
            terrain = self.plan.terrain.with_mu(mu)
        else:
            terrain = self.terrain
        if widen != self.sim.widen or terrain is not self.sim.terrain:
            self.sim.set_terrain(terrain, widen=widen)
        start_regions = self.plan.instant_regions[0]
        self._mu = np.array([terrain.region(name).mu for name in start_regions])
        self._payload = self.plan.payload if payload is None else payload
        # the walls and payload the environment was made with, not what this reset drew
        self._nominal_mu = np.array([self.terrain.region(name).mu for name in start_regions])
        self._nominal_payload = self.plan.payload
        known_mu, known_payload = self._friction_and_payload()
        params = self.plan.params
        self.sim.set_body_mass(params.body_mass + self._payload)
        nominal_kp = np.tile(np.asarray(params.joint_stiffness, dtype=float), (N_LEGS, 1))
        self.sim.set_gains(kp=nominal_kp * (1.0 if scale is None else scale), kd=params.joint_damping)
        self.controller = self._controller(widen)
        self.current_plan, self.replans, self._walls = self.plan, [], self.terrain
        self._expert_cache = {}   # per knowledge: (step, forces), the expert solved once per step
        try:
            q0 = self.controller.joint_angles(0)  # IK of the executed toes
        except UnreachableError as err:
            warnings.warn(f"the randomised wall gap (+{2 * widen:.4f} m) puts a start toe out of reach "
                          f"({err}); this episode uses the planned gap", stacklevel=2)
            self.sim.set_terrain(terrain, widen=0.0)
            self.controller = self._controller(0.0)
            q0 = self.controller.joint_angles(0)
            gap = None
        # the gains the set-points are computed with: the servos' own where they are known (the
        # privileged expert knows every parameter the reset drew)
        known = (self.settings.known_servo_gains or self.settings.expert_knowledge == "privileged") \
            and scale is not None
        self.controller.joint_stiffness = (np.asarray(params.joint_stiffness, dtype=float) * scale if known
                                           else params.joint_stiffness)
        self._drawn = {"mu": mu, "payload": payload, "stiffness_scale": scale, "wall_gap": gap}
        if self._internal.plan is not self.controller.plan:
            self._internal = InternalForces(self.controller.plan)
        plan = self.controller.plan
        stance = Stance(plan.instant_toes[0], plan.normals[0], q0, np.ones(N_LEGS, bool), known_mu,
                        plan.instant_com[0], self.controller.command(0).rotation_body_to_world,
                        known_payload)
        forces = self._expert_forces(stance)
        if forces is None:
            forces = self._fallback_forces(stance)
        self.controller.reset(forces)
        first = self.controller.command(0)
        targets = self.controller.targets_for(0, forces)
        self.sim.reset(first.com, first.rotation_body_to_world, q0, targets)
        self._step, self._command = 0, first
        toes = self.sim.toe_positions()
        self._slip.reset(toes.ravel().tolist())
        self._footholds.reset(toes)
        self._tracking.reset()
        self._payload_estimate.reset(self._nominal_payload)
        if self._servo_gains is not None:
            self._servo_gains.reset()
        if self._turn is not None:
            self._turn.reset()
        self._read()
        self._progress = self._path.progress(self._readout.body.position, self._segment())
        return self._observation(), self._info(0.0)

    def _fallback_forces(self, stance: Stance) -> np.ndarray:
        """Each stance toe carries its share of the weight up and pushes 40 N into its wall."""
        weight = (self.hexapod.params.mass + stance.payload) * self.hexapod.params.gravity
        legs = stance.in_stance
        forces = np.zeros((N_LEGS, 3))
        forces[legs] = 40.0 * stance.normals[legs] + [0.0, 0.0, weight / legs.sum()]
        return forces

    @property
    def drawn(self) -> dict[str, float | None]:
        """What the last reset drew (``settings.randomize``): ``mu`` (every wall's friction),
        ``payload`` [kg], ``stiffness_scale`` (of the servos' gains) and ``wall_gap`` (added to the
        gap between the walls [m]); None for what was not drawn (nominal)."""
        return dict(self._drawn)

    # --- actions ------------------------------------------------------------------------

    @property
    def command(self) -> Command | None:
        """The command of the step last executed (the schedule's first after a reset; None before)."""
        return self._command

    def action_to_forces(self, action) -> np.ndarray:
        """The forces an action (in ``action_mode``) asks for: wall on toe, world frame, (6, 3) [N].

        Uses the contact frames of the footholds the next step applies it at (and, in the residual
        and internal modes, the measured stance); ``"forces"`` entries are clipped to [-1, 1], the
        other modes' forces to the action's force box.
        """
        self._require_reset()
        values = self.action_mapping.decode(action, self._action_size)
        return self._forces_of(values, self._upcoming())

    def forces_to_action(self, forces, clip: bool = True) -> np.ndarray:
        """The action (in ``action_mode``) asking for ``forces`` (6, 3) [N, world frame], float32;
        entries clipped to [-1, 1] unless ``clip`` is False (the residual and internal modes take
        entries beyond it: the safety filter's output)."""
        command = self._upcoming()
        mode = self.settings.action_mode
        if mode == "forces":
            return self.action_mapping.to_action(forces, command.frames)
        local = np.einsum("lij,lj->li", command.frames, np.asarray(forces, dtype=float))
        if mode == "residual":
            expert = np.einsum("lij,lj->li", command.frames, self.expert_world_forces())
            residual = np.where(command.in_stance[:, None], local - expert, 0.0)
            action = residual.ravel() / self.settings.residual_scale
        else:
            matrices = StanceMatrices.of(self.hexapod, self.measured_stance())
            action = self._internal.to_coordinates(local[matrices.legs], matrices, command.instant,
                                                   self.settings.internal_scale)
        return (np.clip(action, -1.0, 1.0) if clip else action).astype(np.float32)

    def _forces_of(self, values: list[float], command: Command) -> np.ndarray:
        """World forces (6, 3) [N] of an action's decoded ``values`` applied with ``command``."""
        s = self.settings
        if s.action_mode == "forces":
            return self.action_mapping.to_forces(values, command.frames)
        frames = command.frames
        if s.action_mode == "residual":
            local = np.einsum("lij,lj->li", frames, self.expert_world_forces())
            local = local + s.residual_scale * np.asarray(values).reshape(N_LEGS, 3)
        else:
            matrices = StanceMatrices.of(self.hexapod, self.measured_stance())
            local = np.zeros((N_LEGS, 3))
            local[matrices.legs] = self._internal.to_local(np.asarray(values), matrices, command.instant,
                                                           s.internal_scale)
        local = bounded(local, s.normal_force_range, s.tangent_force_max)
        local[~command.in_stance] = 0.0
        return np.einsum("lji,lj->li", frames, local)

    def _upcoming(self) -> Command:
        """The command the next action is applied with (the last one once the schedule is done).

        The expert, the safety filter and the action's frames must use its stance mask, not the
        one of the step just executed: on the step a leg lifts or lands the two differ.
        """
        return self.controller.command(min(self._step, self.controller.n_steps - 1))

    def _knowledge(self, knowledge: str | None) -> str:
        """``knowledge`` checked, None resolved to the environment's ``expert_knowledge``."""
        if knowledge is None:
            return self.settings.expert_knowledge
        if knowledge not in KNOWLEDGE:
            raise InvalidValueError("knowledge", knowledge, f"be one of {KNOWLEDGE} or None")
        return knowledge

    def _friction_and_payload(self, knowledge: str | None = None) -> tuple[np.ndarray, float]:
        """The walls' friction at the toes (6,) and the payload [kg] as ``knowledge`` knows them
        (None: the environment's ``expert_knowledge``: what the expert and the filter use)."""
        knowledge = self._knowledge(knowledge)
        if knowledge == "privileged":
            return self._mu, self._payload
        if knowledge == "payload":
            return self._nominal_mu, self._payload
        if knowledge == "estimated":
            return self._nominal_mu, self._payload_estimate.payload
        return self._nominal_mu, self._nominal_payload

    def measured_stance(self, knowledge: str | None = None) -> Stance:
        """The stance as measured now: toes, body pose and joint angles from the simulator, with
        the stance mask and footholds' normals the next action is applied with, the walls' friction
        and the payload as ``knowledge`` knows them (None: the environment's ``expert_knowledge``;
        ``"nominal"``: the walls the environment was made with and the plan's payload, whatever a
        randomised reset drew; ``"privileged"``: the drawn ones; ``"payload"``: the drawn payload on
        the nominal walls) and, with
        ``acceleration_feedforward``, the planned body's acceleration (its inertial load ``m a``
        joins gravity's). One object per step and knowledge, shared by every caller: do not change
        its arrays."""
        self._require_reset()
        knowledge = self._knowledge(knowledge)
        # one stance per readout, step, plan and knowledge: the expert, an action's residual and the
        # safety filter all read it in the same control step (and its derived matrices with it)
        cached = self._stance_cache.get(knowledge)
        if (cached is not None and cached[0][0] is self._readout and cached[0][1] == self._step
                and cached[0][2] is self.controller):
            return cached[1]
        key = (self._readout, self._step, self.controller)
        reading, upcoming = self._readout, self._upcoming()
        body = reading.body
        acceleration = (self.controller.planned_acceleration(upcoming.step)
                        if self.settings.acceleration_feedforward else None)
        mu, payload = self._friction_and_payload(knowledge)
        fields = (reading.toe_positions, upcoming.normals, reading.joint_angles, upcoming.in_stance, mu,
                  body.position, body.rotation_body_to_world, payload, acceleration)
        normals, frames = self._unit_normals(upcoming)
        if reading.finite and normals is not None:  # checked already: the readout and the command's
            stance = Stance.trusted(*fields[:1], normals, *fields[2:], frames=frames)
        else:  # the checks say what is wrong (a ValueError)
            stance = Stance(*fields)
        self._stance_cache[knowledge] = (key, stance)
        return stance

    def _unit_normals(self, command: Command) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The command's footholds' unit normals and their contact frames as a checked
        :class:`Stance` holds them, once per set of footholds (they change where a leg lands);
        None where that command cannot make one (fewer than three stance legs)."""
        key = command.normals.tobytes() + command.in_stance.tobytes()
        cached = self._command_normals
        if cached is None or cached[0] != key:
            normals = frames = None
            if int(np.count_nonzero(command.in_stance)) >= 3 and command.in_stance.dtype == bool:
                normals = unit_normals(command.normals)
                frames = contact_frames(normals)
            cached = self._command_normals = (key, normals, frames)
        return cached[1], cached[2]

    def measured_contact_forces(self) -> np.ndarray:
        """The forces the walls exert on the toes now, world frame, (6, 3) [N] (the simulator's
        contact forces; a robot would estimate them from its joint torques through J^-T)."""
        self._require_reset()
        return self._readout.contacts.forces.copy()

    def realisation_error_vectors(self) -> np.ndarray:
        """Each toe's measured force minus the force the last step commanded it, ``f_measured -
        f_commanded``, world frame, (6, 3) [N]; NaN rows for a toe that was not a loaded stance toe in
        that step (not in stance, or pressing with less than ``slip_load``). The commanded forces are
        those the servos were set for (the controller's blend during unload and preload), before any
        force tracking's correction."""
        self._require_reset()
        loaded = loaded_legs(self._command.in_stance.tolist(), self._normal, self.settings.slip_load)
        errors = self._readout.contacts.forces - self.controller.last_forces
        return np.where(np.asarray(loaded)[:, None], errors, np.nan)

    def realisation_errors(self) -> np.ndarray:
        """How far each toe's measured force is from the force the last step commanded it,
        ``||f_measured - f_commanded||``, (6,) [N]; NaN for a toe that was not a loaded stance toe
        (:meth:`realisation_error_vectors`)."""
        return np.linalg.norm(self.realisation_error_vectors(), axis=1)

    def expert_action(self, knowledge: str | None = None) -> np.ndarray:
        """The plan's forces made safe at the measured stance, in action units, (18,) float32.

        ``knowledge``: what the expert knows of a randomised episode's friction and payload (None:
        the environment's ``expert_knowledge``). ``"privileged"`` in an environment whose own is
        ``"nominal"`` is a privileged teacher's label: the drawn friction and payload in the
        forces, the set-points still through the servo gains the environment knows, as for any
        agent's action.

        With ``expert_tracks_plan`` (the default) the forces of the plan's upcoming instant,
        projected onto the safe set at the measured stance (the nearest forces that balance the
        load there within the plan's S_mu, S_tau, normal-force band and the action's box): the
        plan executed (the commanded normal forces within 0.1 % of the plan's at the 90th
        percentile on the built-ins). While a landing leg preloads, where that set is empty, or
        without tracking, the force planner's optimum at the measured stance. Both keep within the
        action's box (``normal_force_range``, ``tangent_force_max``), so the action is their
        balanced set exactly. Clipping an unbounded
        optimum instead (normals up to ≈ 260 N at a six-leg stance) leaves a net force: on angled
        walls the clipped normals' sideways components no longer cancel the friction that holds
        the body against them (≈ 25 N at 10 deg), the body drifts along y during the preload and
        the stance toes slide at the next push.

        Where the planner finds none within ``expert_min_normal_force`` and
        ``expert_max_normal_force``, the safe forces nearest to those commanded now; where no forces
        are safe (or the state is not a valid stance), the plan's forces of the current instant.
        """
        self._require_reset()
        return self.forces_to_action(self.expert_world_forces(knowledge))

    def expert_world_forces(self, knowledge: str | None = None) -> np.ndarray:
        """The forces of :meth:`expert_action` before the action mapping, (6, 3) [N, world
        frame], solved once per step and knowledge."""
        knowledge = self._knowledge(knowledge)
        step, forces = self._expert_cache.get(knowledge, (-1, None))
        if step == self._step:
            return forces
        try:
            forces = self._expert_forces(self.measured_stance(knowledge), self.controller.last_forces,
                                         self._upcoming().instant)
        except ValueError:  # a non-finite measurement: the episode is ending anyway
            forces = None
        if forces is None:
            forces = self.controller.plan.forces[self._upcoming().instant]
        self._expert_cache[knowledge] = (self._step, forces)
        return forces

    def _expert_forces(self, stance: Stance, reference: np.ndarray | None = None,
                       instant: int = 0) -> np.ndarray | None:
        """The expert's forces at ``stance`` (6, 3) [N, world frame] on the way to the plan's
        ``instant``, or None where none are safe.

        With ``expert_tracks_plan`` and the instant's stance (not while a landing leg preloads), the
        plan's forces of ``instant`` projected onto the first of :attr:`expert_planners`' feasible
        sets. Elsewhere, or where that set is empty, the first planner's optimum: projected, the
        plan's forces with the landing leg lifted would give it the least load the floor allows, and
        on band-4 of the suite at its mu_min that toe, landing, sat at the edge of its cone (measured
        S_mu 1.00; 1.37 with the optimum). Where the first planner finds none and the forces commanded
        now are known (``reference``), with ``expert_continuity`` the safe forces nearest to those
        (the plan's S_mu, S_tau, f_min and the action's box: the last planner's feasible set), else
        the last planner's optimum.
        Switching straight to another optimum moves a toe's force by up to 70 N in one step (the
        obstacle climb under randomisation): a neighbour unloads, lifts off and slides.
        Both projections keep ``expert_realised_s_mu`` for every force within
        ``expert_realisation_margin`` of each toe's (where that and the safe set meet). Where the
        nearest safe forces do not exist, ``expert_fallback="most-margin"`` takes the forces that
        miss the safe set by the least, near those commanded now; ``"plan"``, None.
        """
        first, *others = self.expert_planners
        plan, s = self.controller.plan, self.settings
        margin = {"realisation_error": s.expert_realisation_margin, "realised_s_mu": s.expert_realised_s_mu}
        if s.expert_tracks_plan and np.array_equal(plan.in_stance[instant], stance.in_stance):
            loaded = first.settings
            nearest = self.expert_projector.project(
                stance, plan.forces[instant], loaded.s_mu, loaded.min_s_tau,
                loaded.min_normal_force, loaded.max_normal_force, loaded.max_tangent_force, **margin)
            if nearest.feasible:
                return nearest.forces
        result = first.solve(stance)
        if result.found:
            return result.forces
        if reference is not None and s.expert_continuity:
            safe = others[-1].settings if others else first.settings
            nearest = self.expert_projector.project(stance, reference, safe.s_mu, safe.min_s_tau,
                                                    safe.min_normal_force, safe.max_normal_force,
                                                    safe.max_tangent_force, **margin)
            if nearest.feasible or (s.expert_fallback == "most-margin" and nearest.status == Status.OPTIMAL):
                return nearest.forces
            return None
        for planner in others:
            result = planner.solve(stance)
            if result.found:
                return result.forces
        return None

    # --- re-planning and disturbances ------------------------------------------------------

    def _replan(self, done: int) -> dict:
        """Plan the rounds after the first ``done`` again from the measured state, switch to the new
        plan when one is found, and return the record ``info["replan"]`` reports.

        The start is the measured body pose and each toe's measured foothold (where it stands,
        :class:`~climb_env.gait.MeasuredFootholds`), moved back by a randomised gap's widening
        into the planner's coordinates, on the region of its wall it stands on; the walls are
        :meth:`set_walls`' if they moved, with the friction and payload ``expert_knowledge`` knows.
        """
        reading, widen = self._readout, self.sim.widen
        walls = self._walls
        if self.settings.expert_knowledge == "privileged" and self._drawn.get("mu") is not None:
            walls = walls.with_mu(self._drawn["mu"])
        planned = self.current_plan
        k = self.controller.segment_at(self._step).instant
        standing = np.where(np.isfinite(self._footholds.positions), self._footholds.positions,
                            reading.toe_positions)
        toes, regions = np.empty((N_LEGS, 3)), []
        for leg in range(N_LEGS):
            name = planned.instant_regions[k][leg]
            normal = walls.region(name).normal if name in {r.name for r in walls.regions} else np.zeros(3)
            toes[leg] = standing[leg] + widen * normal
            region = walls.region_at(toes[leg], wall_of(leg), tol=5e-3)
            regions.append(region.name if region is not None else name)
        body = reading.body
        record = {"round": done, "status": "", "reason": "", "time": 0.0, "posture_time": 0.0,
                  "force_time": 0.0, "nodes": 0, "gap": float("inf"), "switched": False}
        try:
            start = StartPosture(body.position, rpy_from_rotation(body.rotation_body_to_world), toes,
                                 tuple(regions))
            _, known_payload = self._friction_and_payload()
            result = replan_remaining(planned, done, start, terrain=walls, payload=known_payload,
                                      time_limit=self.settings.replan_time_limit, hexapod=self.hexapod)
        except Exception as err:  # noqa: BLE001 (a non-finite state, a solver's failure): never mid-episode
            record.update(status="error", reason=f"the current plan is kept: {type(err).__name__}: {err}")
            self.replans.append(record)
            return record
        record.update(status=str(result.status), reason=result.reason, time=result.total_time,
                      posture_time=result.posture_time, force_time=result.force_time, nodes=result.nodes,
                      gap=result.gap)
        if result.found:
            controller = self._executor(result.plan, widen)
            controller.reset(self.controller.last_forces)
            controller.joint_stiffness = self.controller.joint_stiffness
            self.controller, self.current_plan = controller, result.plan
            if self.settings.action_mode == "internal":
                self._internal = InternalForces(controller.plan)
            self._expert_cache = {}
            record["switched"] = True
        else:
            record["reason"] = f"the current plan is kept: {result.reason}"
        self.replans.append(record)
        return record

    def set_walls(self, terrain: Terrain) -> None:
        """Move the walls mid-episode: the simulator's walls become ``terrain``'s (with the episode's
        friction and wall gap). The robot keeps executing its plan; with ``replan="round"`` the next
        re-plan plans on the new walls. The next :meth:`reset` restores the environment's walls."""
        self._require_reset()
        if not isinstance(terrain, Terrain):
            raise TypeError(f"terrain must be a planner.Terrain, got {type(terrain).__name__}")
        mu = self._drawn.get("mu")
        self.sim.set_terrain(terrain if mu is None else terrain.with_mu(mu), widen=self.sim.widen)
        self._walls = terrain if self.settings.mu is None else terrain.with_mu(self.settings.mu)

    def push_body(self, force, seconds: float) -> None:
        """Push the body with ``force`` (3,) [N, world frame] at its centre of mass for the next
        ``seconds`` [s] of steps (a disturbance)."""
        self._require_reset()
        if not np.isfinite(seconds) or seconds < 0:
            raise InvalidValueError("seconds", seconds, "be a non-negative duration [s]")
        self.sim.push(force, int(round(seconds / self.sim.control_dt)))

    # --- stepping -------------------------------------------------------------------------

    def _require_reset(self) -> None:
        if self._command is None:
            raise RuntimeError("call reset() before step(), measured_stance() or expert_action()")

    def step(self, action):
        self._require_reset()
        values = self.action_mapping.decode(action, self._action_size)
        step, before = self._step, self._command
        command = self.controller.command(step)  # _upcoming() while the schedule lasts
        forces = self._forces_of(values, command)
        footholds = self._footholds.positions if self.settings.measured_footholds else None
        try:
            body = self._readout.body
            turn = (None if self._turn is None
                    else self._turn.update(body.rotation_body_to_world, command.rotation_body_to_world))
            if command.phase not in self.settings.swing_turn_phases:
                turn = None  # the filter still follows the body, for the phases that use it
            targets = self.controller.joint_targets(step, forces, body.position - command.com, footholds,
                                                    self._tracking.active_correction, turn)
        except (UnreachableError, np.linalg.LinAlgError) as err:  # e.g. a randomised gap out of reach
            self._command = command
            return self._ended(f"kinematics: no servo targets at step {step}: {err}")
        self.sim.set_joint_targets(targets)
        angles_before = self._readout.joint_angles
        self.sim.step()
        self._command, self._step = command, step + 1
        if self.render_mode == "human":
            self.sim.follow_camera()
        if not self._read():
            return self._ended("physics: the simulator returned a non-finite state")
        self._footholds.update(command.swing_leg, command.phase, command.in_stance,
                               self._readout.toe_positions, self._normal)
        self._payload_estimate.update(self._readout.contacts.forces)
        if self._servo_gains is not None:
            reading = self._readout
            self._servo_gains.update(self.sim.applied_torques, targets, reading.joint_angles,
                                     reading.joint_velocities)
            self.controller.joint_stiffness = self._servo_gains.gains
        self._tracking.update(self.controller.last_forces, self._readout.contacts.forces,
                              command.in_stance & before.in_stance & self._readout.contacts.in_contact)
        loaded = loaded_legs(command.in_stance.tolist(), self._normal, self.settings.slip_load)
        moved, slip = self._slip.hold(loaded, before.in_stance.tolist())
        reward, reward_info = self._get_rew(values, moved)
        s_mu, s_tau = self._safety_factors(loaded)
        cost = step_cost(moved, self.settings.slip_cost, self._readout.peak_torque,
                         self.hexapod.params.tau_max, s_mu)
        terminated, success, reason = self._get_termination(slip)
        info = self._info(cost, reward_info, s_mu, s_tau, reason=reason, success=success, slip=max(slip))
        if self.settings.replan == "round" and self._step in self._round_starts and not terminated:
            # the next step starts a round: plan the rest from here, before the next action is chosen
            info["replan"] = self._replan(self._round_starts[self._step])
        # the servos' mechanical work in the step, |tau . dq| per joint (motoring and braking alike)
        moved = self._readout.joint_angles - angles_before
        info["energy"] = float(np.abs(self.sim.mean_torques * moved).sum())
        self._next_commands()
        return self._observation(), reward, terminated, False, info

    def _next_commands(self) -> None:
        """Computes the next step's command, and with ``acceleration_feedforward`` the one after it
        (the planned acceleration at the next step is a second difference over them): work of the
        schedule each step needs once, done in the step rather than by whichever of the expert, the
        safety filter or the next step first reads the stance (the controller keeps them)."""
        last = self.controller.n_steps - 1
        self.controller.command(min(self._step, last))
        if self.settings.acceleration_feedforward:
            self.controller.command(min(self._step + 1, last))

    def _get_rew(self, values: list[float], moved: list[float]) -> tuple[float, dict[str, float]]:
        """The step's reward and its terms, from the action's 18 ``values`` and the loaded stance
        toes' motion in the step (``moved`` [m]); advances the progress along the COM path."""
        s, reading = self.settings, self._readout
        progress = self._path.progress(reading.body.position, self._segment())
        tau_max = self.hexapod.params.tau_max
        # The excess is zero unless a servo went above the soft limit: no array arithmetic then.
        excess = (torque_excess(self.sim.peak_torques, tau_max, s.torque_soft_limit)
                  if reading.peak_torque / tau_max > s.torque_soft_limit else 0.0)
        terms = (progress_term(s.progress_reward, progress, self._progress),
                 slip_term(s.slip_penalty, moved),
                 torque_term(s.torque_penalty, excess),
                 effort_term(s.effort_penalty, values, self._command.in_stance.tolist()))
        self._progress = progress
        reward = terms[0] + terms[1] + terms[2] + terms[3]
        return float(reward), dict(zip(REWARD_TERMS, terms))

    def _get_termination(self, slip: list[float]) -> tuple[bool, bool, str]:
        """(terminated, success, reason) after a step, from the loaded stance toes' ``slip`` [m]."""
        s, command, body = self.settings, self._command, self._readout.body
        tilt = tilt_angle(command.rotation_body_to_world, body.rotation_body_to_world)
        reason = termination_reason(command.com[2] - body.position[2], tilt, slip, s.max_drop, s.max_tilt,
                                    s.max_slip)
        success = not reason and self._step >= self.controller.n_steps
        if success:
            reason = "success: the plan is complete"
        return bool(reason), success, reason

    def _ended(self, reason: str):
        """The step's return when it failed before its measurements (no reward, cost 1)."""
        return self._observation(safe=True), 0.0, True, False, self._info(1.0, reason=reason)

    # --- measurements -------------------------------------------------------------------

    def _read(self) -> bool:
        """Read the simulator after a step; False when its state is not finite (a blow-up).

        Besides the readout, measures the magnitudes of each toe's normal and friction forces and
        of its motions for the slip bookkeeping, all in one row-norm computation.
        """
        reading = self._readout = self.sim.readout()
        toes = reading.toe_positions.ravel().tolist()
        offsets = np.array(self._slip.offsets(toes)).reshape(2 * N_LEGS, 3)
        norms = _row_norms(np.concatenate((reading.contacts.normal, reading.contacts.friction,
                                           offsets))).tolist()
        self._normal, self._tangential = norms[:N_LEGS], norms[N_LEGS:2 * N_LEGS]
        self._slip.measured(toes, norms[2 * N_LEGS:3 * N_LEGS], norms[3 * N_LEGS:])
        return reading.finite

    def _safety_factors(self, legs: list[bool]) -> tuple[float, float]:
        """Measured S_mu over the loaded stance toes ``legs`` (6 bools) and S_tau over every servo."""
        return measured_safety_factors(legs, self._mu.tolist(), self._normal, self._tangential,
                                       self._readout.peak_torque, self.hexapod.params.tau_max)

    def _segment(self) -> int:
        """The segment of the planned COM path the current instant's round climbs."""
        return int(self.plan.instant_round[self._command.instant]) - 1

    def _observation(self, safe: bool = False) -> np.ndarray:
        command, reading = self._command, self._readout
        body = reading.body
        # The vector part of R_plan^T R, from its entries as plain floats.
        (_, r01, r02), (r10, _, r12), (r20, r21, _) = (
            command.rotation_body_to_world.T @ body.rotation_body_to_world).tolist()
        local = np.einsum("lij,lj->li", command.frames, reading.contacts.forces)
        # One concatenation (the table of the module docstring, in order) instead of a slice
        # assignment per entry, cast to float32 as it goes (after nan_to_num when safe).
        obs = np.concatenate((
            body.position - command.com,
            (0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)),
            body.linear_velocity, body.angular_velocity, reading.joint_angles, reading.joint_velocities,
            local / self.hexapod.params.weight,
            reading.contacts.in_contact,
            self._upcoming().in_stance,  # the legs whose entries the next action uses
            (self._step / self.controller.n_steps,),
            _PHASE_ONE_HOT[command.phase]), axis=None, dtype=np.float64 if safe else np.float32)
        if safe:
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
        return obs

    def _info(self, cost: float, terms: dict[str, float] | None = None, s_mu: float | None = None,
              s_tau: float | None = None, *, reason: str = "", success: bool = False,
              slip: float = 0.0) -> dict:
        if s_mu is None:
            loaded = loaded_legs(self._command.in_stance.tolist(), self._normal, self.settings.slip_load)
            s_mu, s_tau = self._safety_factors(loaded)
        if terms is None:
            terms = dict.fromkeys(REWARD_TERMS, 0.0)
        info = {**terms, "cost": cost, "s_mu": s_mu, "s_tau": s_tau,
                "instant": self._command.instant, "phase": self._command.phase,
                "progress": self._progress, "slip": slip, "max_slip": self._slip.max_slip,
                "is_success": success}
        if reason:
            info["termination_reason"] = reason
        return info

    # --- rendering and lifetime --------------------------------------------------------

    def render(self):
        if self.render_mode == "rgb_array":
            return self.sim.render()
        if self.render_mode == "human":
            self.sim.follow_camera()
        return None

    def close(self) -> None:
        if getattr(self, "sim", None) is not None:
            self.sim.close()
