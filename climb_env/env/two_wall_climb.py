"""``TwoWallClimb-v0``: the hexapod braced between two walls in PyBullet, climbing a planned gait.

The environment executes a :class:`~planner.climb.ClimbPlan` with a :class:`GaitController` on a
fixed schedule; the agent chooses the **contact forces** the stance toes should exert, which the
controller turns into servo targets through the stiffness model. The planner's own choice is
:meth:`TwoWallClimbEnv.expert_action`.

Action, Box(-1, 1, (18,), float32): the desired force of the wall on each toe in its contact frame
(normal, t1 horizontal, t2 up; :func:`planner.stance.contact_frames`), leg-major (leg i: entries
3i..3i+2, legs LF, LM, LB, RF, RM, RB). The normal entry a maps linearly onto
:data:`NORMAL_FORCE_RANGE` (a = -1: no push, a = 1: the largest), each tangential entry onto
``a * TANGENT_FORCE_MAX``. A lifted leg's entries are ignored.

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

Reward per step: ``reward_progress`` (``PROGRESS_REWARD`` times the advance of the measured body
along the plan's COM path, as a fraction of it) plus the penalties ``reward_slip`` (slip of the
loaded stance toes), ``reward_torque`` (servo torques above ``TORQUE_SOFT_LIMIT`` of the limit) and
``reward_effort`` (squared action); each term is in ``info``. ``info["cost"]`` is 1.0 on a step
with a safety violation (a loaded stance toe slipping more than ``SLIP_COST`` this step, a servo at
its torque limit, or measured S_mu < 1 over the loaded stance toes), else 0.0. The episode
terminates when the robot falls (body ``MAX_DROP`` below plan, tilted more than ``MAX_TILT``, a
loaded stance toe slipped more than ``MAX_SLIP`` since it was loaded, or a non-finite physics
state) with ``info["termination_reason"]``, or when
the plan is complete (``info["is_success"] = True``).
"""

from __future__ import annotations

import dataclasses
import math
import operator
import warnings
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from climb_env.gait import PHASES, GaitController, GaitTiming, executed_plan
from climb_env.plan_store import make_plan, shipped_plan
from climb_env.sim import ClimbSim
from planner import N_LEGS, ClimbPlan, ForcePlanner, Hexapod, Stance, Terrain, UnreachableError

NORMAL_FORCE_RANGE = (0.0, 160.0)
"""Normal force an action entry of -1 and +1 asks for [N]. The plans mostly stay below ≈ 120 N, but
the force planner's optimum at the first push of a round reaches 160-190 N, and its re-solve at a
measured six-leg stance up to ≈ 260 N; the expert is bounded to this range (see
:meth:`TwoWallClimbEnv.expert_action`)."""
TANGENT_FORCE_MAX = 80.0
"""Tangential force an action entry of ±1 asks for, per tangent [N]."""
PROGRESS_REWARD = 10.0
"""Reward for moving the body along the whole planned COM path."""
SLIP_PENALTY = 100.0
"""Penalty per metre of stance toe slip in a step (summed over the toes) [1/m]."""
TORQUE_SOFT_LIMIT = 0.8
"""Fraction of tau_max above which servo torque is penalised."""
TORQUE_PENALTY = 1.0
"""Penalty per joint and unit of |tau| / tau_max above the soft limit."""
EFFORT_PENALTY = 1e-3
"""Penalty per unit of squared action at the stance legs."""
SLIP_COST = 1e-3
"""A stance toe moving more than this in one step counts as a slip violation [m]."""
MAX_DROP = 0.15
"""The episode ends when the body is this far below its planned height [m]."""
MAX_TILT = math.radians(30.0)
"""... or tilted this much from its planned orientation [rad] ..."""
MAX_SLIP = 0.03
"""... or a stance toe has slid this far since it was placed [m]."""
EXPERT_MIN_NORMAL_FORCE = 0.0
"""Least normal force the expert asks of a stance toe [N] (the planner's f_min). The optimum often
leaves a stance toe unloaded; raising this to 5-10 N made the steps climb fail (more torque, more
slip elsewhere), so the expert keeps the paper's f_min = 0."""
SLIP_LOAD = 5.0
"""Slip is measured on stance toes pressing with at least this normal force [N]: an unloaded toe
carries nothing, and it slides with the smallest motion of the body (up to ≈ 15 mm on the steps
climb) without any effect on the robot; its anchor follows it until it is loaded again."""
OBS_SIZE = 86
_PHASE_ONE_HOT = dict(zip(PHASES, np.eye(len(PHASES))))


@dataclass(frozen=True)
class Randomization:
    """Ranges drawn from ``env.np_random`` at each reset (uniform); None leaves a quantity nominal.

    Attributes:
        mu: friction coefficient of every wall, (low, high).
        payload: extra mass on the body [kg], (low, high).
        stiffness_scale: factor on the simulated servo P gains, (low, high); the controller keeps
            the planner's nominal gains, so this is a model error.
        wall_gap: change of the distance between the walls [m], (low, high); the plan's toes move
            with the walls.
    """

    mu: tuple[float, float] | None = (0.8, 1.2)
    payload: tuple[float, float] | None = (0.0, 1.0)
    stiffness_scale: tuple[float, float] | None = (0.9, 1.1)
    wall_gap: tuple[float, float] | None = (-0.01, 0.01)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            low, high = (float(v) for v in value)
            if not (np.isfinite(low) and np.isfinite(high) and low <= high):
                raise ValueError(f"Randomization.{f.name} must be a range (low, high), got {value}")
            object.__setattr__(self, f.name, (low, high))
        if self.mu is not None and self.mu[0] <= 0:
            raise ValueError(f"Randomization.mu must stay positive, got {self.mu}")
        if self.payload is not None and self.payload[0] < 0:
            raise ValueError(f"Randomization.payload must be non-negative [kg], got {self.payload}")
        if self.stiffness_scale is not None and self.stiffness_scale[0] <= 0:
            raise ValueError(f"Randomization.stiffness_scale must be positive, got {self.stiffness_scale}")


NOMINAL = Randomization(None, None, None, None)


def _row_norms(rows: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", rows, rows))


def _randomization(value) -> Randomization:
    if value is False or value is None:
        return NOMINAL
    if value is True:
        return Randomization()
    if isinstance(value, Randomization):
        return value
    if isinstance(value, dict):
        unknown = set(value) - {f.name for f in dataclasses.fields(Randomization)}
        if unknown:
            raise ValueError(f"randomize: unknown keys {sorted(unknown)}; use mu, payload, "
                             "stiffness_scale, wall_gap")
        return dataclasses.replace(NOMINAL, **value)
    raise TypeError(f"randomize must be a bool, a dict or a Randomization, got {type(value).__name__}")


class TwoWallClimbEnv(gym.Env):
    """The climbing environment; see the module docstring and the README for the spaces.

    Args:
        scenario: a built-in scenario name of :mod:`planner.scenarios` (its shipped plan is used)
            or a :class:`~planner.terrain.Terrain` (planned now, 10-60 s).
        mu: friction coefficient of every wall, overriding the terrain's (the plan is kept).
        control_hz: control (environment step) rate [Hz].
        substeps: physics substeps per control step; the physics step is
            ``1 / (control_hz * substeps)`` [s] (DESIGN §6: 1/240 s works, 1/120 s falls).
        randomize: False, True (the default :class:`Randomization` ranges), a dict of its fields
            or a :class:`Randomization`.
        render_mode: None, ``"rgb_array"`` or ``"human"`` (a PyBullet GUI window).
        plan: an explicit plan to execute (its terrain is simulated); overrides ``scenario``.
        timing: the gait's phase durations.
        rounds: rounds to plan for a custom terrain (default: the fewest the step bounds allow).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, scenario: str | Terrain = "steps", *, mu: float | None = None,
                 control_hz: float = 30.0, substeps: int = 8, randomize=False,
                 render_mode: str | None = None, plan: ClimbPlan | None = None,
                 timing: GaitTiming | None = None, rounds: int | None = None) -> None:
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        if not (np.isfinite(control_hz) and control_hz > 0):
            raise ValueError(f"control_hz must be positive [Hz], got {control_hz}")
        if mu is not None and not (np.isfinite(mu) and mu > 0):
            raise ValueError(f"mu must be a positive friction coefficient, got {mu}")
        self.render_mode = render_mode
        self.randomization = _randomization(randomize)
        if plan is None:
            if isinstance(scenario, Terrain):
                plan = make_plan(scenario, rounds)
            elif isinstance(scenario, str):
                plan = shipped_plan(scenario)
            else:
                raise TypeError(f"scenario must be a built-in name or a planner.Terrain, got "
                                f"{type(scenario).__name__}")
        if not isinstance(plan, ClimbPlan):
            raise TypeError(f"plan must be a planner.climb.ClimbPlan, got {type(plan).__name__}")
        if not plan.found:
            raise ValueError(f"cannot execute the plan for {plan.terrain.name!r}: {plan.status}: "
                             f"{plan.reason}; choose other rounds, walls or friction")
        self.plan = plan
        self.hexapod = Hexapod(plan.params)
        self.mu = mu
        self.terrain = plan.terrain if mu is None else plan.terrain.with_mu(mu)
        self.force_planner = ForcePlanner(self.hexapod, s_mu=plan.s_mu_target,
                                          normal_weight=plan.stats.get("normal_weight", 0.1),
                                          min_s_tau=plan.stats.get("min_s_tau", 1.0),
                                          min_normal_force=EXPERT_MIN_NORMAL_FORCE,
                                          max_normal_force=NORMAL_FORCE_RANGE[1],
                                          max_tangent_force=TANGENT_FORCE_MAX)
        self.timing = timing if timing is not None else GaitTiming()
        self.sim = ClimbSim(self.terrain, plan.params, time_step=1.0 / (control_hz * substeps),
                            substeps=substeps, gui=render_mode == "human")
        self.metadata = {**self.metadata, "render_fps": int(round(control_hz))}
        self._controllers: dict[float, GaitController] = {}
        self.controller = self._controller(0.0)

        low, high = NORMAL_FORCE_RANGE
        self._action_scale = np.tile([(high - low) / 2, TANGENT_FORCE_MAX, TANGENT_FORCE_MAX], N_LEGS)
        self._action_offset = np.tile([(high + low) / 2, 0.0, 0.0], N_LEGS)
        self._action_affine = tuple(zip(self._action_scale.tolist(), self._action_offset.tolist()))  # floats
        self.action_space = spaces.Box(-1.0, 1.0, (3 * N_LEGS,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
        path = np.diff(plan.com, axis=0)
        self._path_start, self._path = plan.com[:-1], path
        self._path_length = np.linalg.norm(path, axis=1)
        self._path_total = max(float(self._path_length.sum()), 1e-9)
        self._path_before = np.concatenate([[0.0], np.cumsum(self._path_length)[:-1]])
        self._body_mass = plan.params.body_mass
        self._nominal_kp = np.tile(np.asarray(plan.params.joint_stiffness, dtype=float), (N_LEGS, 1))
        self._mu = np.full(N_LEGS, 1.0)
        self._payload = 0.0
        self._widen = 0.0
        self._step = 0
        self._started = False

    # --- episode set-up -------------------------------------------------------------------

    def _controller(self, widen: float) -> GaitController:
        key = round(widen, 9)
        if key not in self._controllers:
            if len(self._controllers) > 8:  # randomised gaps: keep the nominal one and a few more
                self._controllers = {k: v for k, v in self._controllers.items() if k == 0.0}
            self._controllers[key] = GaitController(executed_plan(self.plan, widen), self.hexapod,
                                                    self.sim.control_dt, self.timing)
        return self._controllers[key]

    def _draw(self, bounds) -> float | None:
        return None if bounds is None else float(self.np_random.uniform(*bounds))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rand = self.randomization
        mu, payload = self._draw(rand.mu), self._draw(rand.payload)
        scale, gap = self._draw(rand.stiffness_scale), self._draw(rand.wall_gap)
        widen = 0.0 if gap is None else gap / 2
        if mu is not None:
            terrain = self.plan.terrain.with_mu(mu)
        else:
            terrain = self.terrain
        if widen != self._widen or terrain is not self.sim.terrain:
            self.sim.set_terrain(terrain, widen=widen)
        self._widen = widen
        self._mu = np.array([terrain.region(name).mu for name in self.plan.instant_regions[0]])
        self._payload = 0.0 if payload is None else payload
        self.sim.set_body_mass(self._body_mass + self._payload)
        self.sim.set_gains(kp=self._nominal_kp * (1.0 if scale is None else scale),
                           kd=self.hexapod.params.joint_damping)
        self.controller = self._controller(widen)
        try:
            q0 = self.controller.targets_for(0, np.zeros((N_LEGS, 3)))  # IK of the executed toes
        except UnreachableError as err:
            warnings.warn(f"the randomised wall gap (+{2 * widen:.4f} m) puts a start toe out of reach "
                          f"({err}); this episode uses the planned gap", stacklevel=2)
            self.sim.set_terrain(terrain, widen=0.0)
            self._widen = 0.0
            self.controller = self._controller(0.0)
            q0 = self.controller.targets_for(0, np.zeros((N_LEGS, 3)))
        plan = self.controller.plan
        stance = Stance(plan.instant_toes[0], plan.normals[0], q0, np.ones(N_LEGS, bool),
                        self._mu, plan.instant_com[0], self.controller.command(0).rotation_body_to_world,
                        self._payload)
        result = self.force_planner.solve(stance)
        forces = result.forces if result.found else self._fallback_forces(stance)
        self.controller.reset(forces)
        first = self.controller.command(0)
        targets = self.controller.targets_for(0, forces)
        self.sim.reset(first.com, first.rotation_body_to_world, q0, targets)
        self._step = 0
        self._command = first
        self._frames = first.frames
        # Toe positions as plain floats, 18 leg-major [m]: where each toe is, and where it was placed.
        self._anchors = self._toe_values = self.sim.toe_positions().ravel().tolist()
        self._readout()
        self._progress = self._path_progress(self._body.position)
        self._max_slip = 0.0
        self._started = True
        return self._observation(), self._info(0.0)

    def _fallback_forces(self, stance: Stance) -> np.ndarray:
        """Each stance toe carries its share of the weight up and pushes 40 N into its wall."""
        weight = (self.hexapod.params.mass + stance.payload) * self.hexapod.params.gravity
        legs = stance.in_stance
        forces = np.zeros((N_LEGS, 3))
        forces[legs] = 40.0 * stance.normals[legs] + [0.0, 0.0, weight / legs.sum()]
        return forces

    # --- actions ------------------------------------------------------------------------

    def action_to_forces(self, action) -> np.ndarray:
        """The forces an action asks for: wall on toe, world frame, (6, 3) [N].

        Uses the contact frames of the footholds the next step applies it at; entries are clipped
        to [-1, 1].
        """
        values = np.asarray(action, dtype=float).reshape(3 * N_LEGS).tolist()
        return self._forces(values, self._upcoming().frames)

    def _forces(self, values: list[float], frames: np.ndarray) -> np.ndarray:
        """:meth:`action_to_forces` of an action's 18 entries as plain floats, in ``frames`` (6, 3, 3)."""
        # Clipped, scaled and offset as plain floats: numpy's per-call cost dominates on 18 values.
        local = [(-1.0 if v < -1.0 else (1.0 if v > 1.0 else v)) * scale + offset
                 for v, (scale, offset) in zip(values, self._action_affine)]
        return np.einsum("lij,li->lj", frames, np.array(local).reshape(N_LEGS, 3))

    def forces_to_action(self, forces) -> np.ndarray:
        """The action asking for ``forces`` (6, 3) [N, world frame], clipped to [-1, 1], (18,) float32."""
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (N_LEGS, 3):
            raise ValueError(f"forces must have shape (6, 3) (wall on toe, world frame), got {forces.shape}")
        local = np.einsum("lij,lj->li", self._upcoming().frames, forces).reshape(3 * N_LEGS)
        return np.clip((local - self._action_offset) / self._action_scale, -1.0, 1.0).astype(np.float32)

    def _upcoming(self):
        """The command the next action is applied with (the last one once the schedule is done).

        The expert, the safety filter and the action's frames must use its stance mask, not the
        one of the step just executed: on the step a leg lifts or lands the two differ.
        """
        return self.controller.command(min(self._step, self.controller.n_steps - 1))

    def measured_stance(self) -> Stance:
        """The stance as measured now: toes, body pose and joint angles from the simulator, with
        the stance mask and footholds' normals the next action is applied with, and the walls'
        friction (known to the robot)."""
        body, upcoming = self._body, self._upcoming()
        return Stance(self._toes, upcoming.normals, self._q, upcoming.in_stance, self._mu,
                      body.position, body.rotation_body_to_world, self._payload)

    def expert_action(self) -> np.ndarray:
        """The force planner's forces at the measured stance, in action units, (18,) float32.

        The planner solves within the action's box (:data:`NORMAL_FORCE_RANGE`,
        :data:`TANGENT_FORCE_MAX`), so the action is its balanced set exactly. Clipping an unbounded
        optimum instead (normals up to ≈ 260 N at a six-leg stance) leaves a net force: on angled
        walls the clipped normals' sideways components no longer cancel the friction that holds
        the body against them (≈ 25 N at 10 deg), the body drifts along y during the preload and
        the stance toes slide at the next push.

        When the planner finds none there (or the state is not a valid stance), the plan's forces
        of the current instant.
        """
        self._require_reset()
        try:
            result = self.force_planner.solve(self.measured_stance())
            forces = result.forces if result.found else None
        except ValueError:  # a non-finite measurement: the episode is ending anyway
            forces = None
        if forces is None:
            forces = self.controller.plan.forces[self._upcoming().instant]
        return self.forces_to_action(forces)

    # --- stepping -------------------------------------------------------------------------

    def _require_reset(self) -> None:
        if not self._started:
            raise RuntimeError("call reset() before step() or expert_action()")

    def step(self, action):
        self._require_reset()
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3 * N_LEGS,):
            raise ValueError(f"action must have shape (18,) (contact forces of the six toes, leg-major), "
                             f"got {a.shape}")
        values = a.tolist()
        if not math.isfinite(sum(values)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise ValueError(f"action contains NaN or inf at entries {bad}; an action must be finite, "
                             "in [-1, 1] (see climb_env.env for its layout)")
        step = self._step
        command = self.controller.command(step)
        stance_legs = command.in_stance
        self._frames = command.frames
        forces = self._forces(values, command.frames)  # command is _upcoming() here
        body_error = self._body.position - command.com
        try:
            targets = self.controller.joint_targets(step, forces, body_error)
        except (UnreachableError, np.linalg.LinAlgError) as err:  # e.g. a randomised gap out of reach
            self._command = command
            reason = f"kinematics: no servo targets at step {step}: {err}"
            return self._observation(safe=True), 0.0, True, False, self._info(1.0, reason=reason)
        self.sim.set_joint_targets(targets)
        self.sim.step()
        previous_mask = self._command.in_stance
        self._command = command
        self._step = step + 1
        if self.render_mode == "human":
            self.sim.follow_camera()

        ok = self._readout()
        terminated, reason = False, ""
        if not ok:
            terminated, reason = True, "physics: the simulator returned a non-finite state"
            return self._observation(safe=True), 0.0, True, False, self._info(1.0, reason=reason)

        # The per-toe bookkeeping in plain floats: numpy's per-call cost dominates on six toes.
        # Toes that (re)join the stance, or carry no load, are anchored where they are now (their
        # slip is zero); the others (held: loaded now and in the stance before) keep their anchors.
        stance = stance_legs.tolist()
        loaded = self._loaded(stance)
        held = [now and before for now, before in zip(loaded, previous_mask.tolist())]
        self._anchors = [anchor if held[i // 3] else toe
                         for i, (anchor, toe) in enumerate(zip(self._anchors, self._toe_values))]
        moved = [m if h else 0.0 for m, h in zip(self._toe_moved, held)]
        slip = [d if h else 0.0 for d, h in zip(self._toe_drift, held)]
        slip_max = max(slip)
        self._max_slip = max(self._max_slip, slip_max)

        progress = self._path_progress(self._body.position)
        reward_progress = PROGRESS_REWARD * (progress - self._progress)
        self._progress = progress
        reward_slip = -SLIP_PENALTY * sum(moved)
        tau_max = self.hexapod.params.tau_max
        # The excess is zero unless a servo went above the soft limit: no array arithmetic then.
        excess = (float(np.maximum(self.sim.peak_torques / tau_max - TORQUE_SOFT_LIMIT, 0.0).sum())
                  if self._peak_torque / tau_max > TORQUE_SOFT_LIMIT else 0.0)
        reward_torque = -TORQUE_PENALTY * excess
        squares = [v * v for leg, used in enumerate(stance) if used for v in values[3 * leg:3 * leg + 3]]
        # numpy's pairwise sum: on 15-18 terms a plain sum() rounds differently.
        reward_effort = -EFFORT_PENALTY * float(np.add.reduce(squares))
        reward = reward_progress + reward_slip + reward_torque + reward_effort

        s_mu, s_tau = self._safety_factors(loaded)
        at_limit = self._peak_torque >= tau_max * (1 - 1e-6)
        cost = 1.0 if (max(moved) > SLIP_COST or at_limit or s_mu < 1.0) else 0.0

        drop = command.com[2] - self._body.position[2]
        tilt = self._tilt()
        if drop > MAX_DROP:
            terminated, reason = True, f"fall: the body is {drop:.3f} m below its planned height"
        elif tilt > MAX_TILT:
            terminated, reason = True, f"fall: the body is tilted {math.degrees(tilt):.1f} deg from plan"
        elif slip_max > MAX_SLIP:
            leg = slip.index(slip_max)
            terminated, reason = True, f"slip: stance toe {leg} slid {slip[leg]:.3f} m"
        success = not terminated and self._step >= self.controller.n_steps
        if success:
            terminated, reason = True, "success: the plan is complete"
        terms = (reward_progress, reward_slip, reward_torque, reward_effort)
        info = self._info(cost, terms, s_mu, s_tau, reason=reason, success=success, slip=slip_max)
        return self._observation(), float(reward), terminated, False, info

    # --- measurements -------------------------------------------------------------------

    def _readout(self) -> bool:
        """Read the simulator after a step; False when its state is not finite (a blow-up).

        Besides the state, measures the magnitudes of each toe's normal and friction forces
        (``_normal``, ``_tangential`` [N]), of its motion since the last readout (``_toe_moved``)
        and of its offset from its anchor (``_toe_drift`` [m]), all in one row-norm computation.
        """
        r = self.sim.readout()
        self._body, self._contacts, self._peak_torque = r.body, r.contacts, r.peak_torque
        self._q, self._qdot, self._toes = r.joint_angles, r.joint_velocities, r.toe_positions
        toes = r.toe_positions.ravel().tolist()
        offsets = list(map(operator.sub, toes + toes, self._toe_values + self._anchors))
        norms = _row_norms(np.concatenate((r.contacts.normal, r.contacts.friction,
                                           np.array(offsets).reshape(2 * N_LEGS, 3)))).tolist()
        self._normal, self._tangential = norms[:N_LEGS], norms[N_LEGS:2 * N_LEGS]
        self._toe_moved, self._toe_drift = norms[2 * N_LEGS:3 * N_LEGS], norms[3 * N_LEGS:]
        self._toe_values = toes
        return r.finite

    def _loaded(self, in_stance: list[bool]) -> list[bool]:
        """Which of the legs ``in_stance`` (6 bools) press with at least :data:`SLIP_LOAD`."""
        return [used and n >= SLIP_LOAD for used, n in zip(in_stance, self._normal)]

    def _safety_factors(self, legs: list[bool]) -> tuple[float, float]:
        """Measured S_mu over the loaded stance toes ``legs`` (6 bools; 0 when none is loaded) and
        S_tau over every servo (the torques actually applied); both capped at 1e3."""
        # Plain floats: numpy's per-call cost dominates on at most six toes.
        ratios = [mu * n / max(t, 1e-12) for used, mu, n, t in
                  zip(legs, self._mu.tolist(), self._normal, self._tangential) if used]
        s_mu = min(min(ratios), 1e3) if ratios else 0.0
        peak = self._peak_torque
        s_tau = min(self.hexapod.params.tau_max / peak, 1e3) if peak > 0 else 1e3
        return s_mu, s_tau

    def _tilt(self) -> float:
        # trace(R_plan^T R) is the sum of the elementwise product.
        trace = float(np.vdot(self._command.rotation_body_to_world, self._body.rotation_body_to_world))
        return math.acos(min(max((trace - 1) / 2, -1.0), 1.0))

    def _path_progress(self, position: np.ndarray) -> float:
        """Fraction of the planned COM path's length (posture to posture) up to ``position``
        projected onto the current round's leg of it."""
        j = int(self.plan.instant_round[self._command.instant]) - 1
        segment, length = self._path[j], self._path_length[j]
        along = 0.0 if length < 1e-9 else float(np.dot(position - self._path_start[j], segment)) / length**2
        along = min(max(along, 0.0), 1.0)
        return (self._path_before[j] + along * length) / self._path_total

    def _observation(self, safe: bool = False) -> np.ndarray:
        command, body = self._command, self._body
        # The vector part of R_plan^T R, from its entries as plain floats.
        (_, r01, r02), (r10, _, r12), (r20, r21, _) = (
            command.rotation_body_to_world.T @ body.rotation_body_to_world).tolist()
        local = np.einsum("lij,lj->li", self._frames, self._contacts.forces)
        # One concatenation (the table of the module docstring, in order) instead of a slice
        # assignment per entry, cast to float32 as it goes (after nan_to_num when safe).
        obs = np.concatenate((
            body.position - command.com,
            (0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)),
            body.linear_velocity, body.angular_velocity, self._q, self._qdot,
            local / self.hexapod.params.weight,
            self._contacts.in_contact,
            self._upcoming().in_stance,  # the legs whose entries the next action uses
            (self._step / self.controller.n_steps,),
            _PHASE_ONE_HOT[command.phase]), axis=None, dtype=np.float64 if safe else np.float32)
        if safe:
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
        return obs

    def _info(self, cost: float, terms=(0.0, 0.0, 0.0, 0.0), s_mu: float | None = None,
              s_tau: float | None = None, *, reason: str = "", success: bool = False,
              slip: float = 0.0) -> dict:
        if s_mu is None:
            s_mu, s_tau = self._safety_factors(self._loaded(self._command.in_stance.tolist()))
        info = {"reward_progress": terms[0], "reward_slip": terms[1], "reward_torque": terms[2],
                "reward_effort": terms[3], "cost": cost, "s_mu": s_mu, "s_tau": s_tau,
                "instant": self._command.instant, "phase": self._command.phase,
                "progress": self._progress, "slip": slip, "max_slip": self._max_slip,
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
