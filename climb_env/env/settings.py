"""The settings of ``TwoWallClimb-v0``: every weight, threshold and range, with its default.

Each field of :class:`EnvSettings` is a keyword of the environment's constructor, hence of
``gym.make("TwoWallClimb-v0", scenario="steps", slip_penalty=50.0)``; the environment keeps the
validated value as ``env.settings``. :class:`Randomization` is what a reset draws.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from climb_env.env.action_modes import ACTION_MODES
from climb_env.errors import InvalidValueError
from climb_env.gait import FOOTHOLD_MARGIN, PHASES, GaitTiming
from planner import PROJECTION_SOLVERS

_NUMBER = (int, float, np.integer, np.floating)
KNOWLEDGE = ("nominal", "payload", "privileged", "estimated")
"""The values of :attr:`EnvSettings.expert_knowledge`."""
REPLAN = (None, "round")
"""The values of :attr:`EnvSettings.replan`."""
EXPERT_FALLBACKS = ("plan", "most-margin")
"""The values of :attr:`EnvSettings.expert_fallback`."""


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

    mu: tuple[float, float] | None = (0.6, 1.2)
    payload: tuple[float, float] | None = (0.0, 3.0)
    stiffness_scale: tuple[float, float] | None = (0.8, 1.2)
    wall_gap: tuple[float, float] | None = (-0.01, 0.01)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            low, high = (float(v) for v in value)
            if not (np.isfinite(low) and np.isfinite(high) and low <= high):
                raise InvalidValueError(f"Randomization.{f.name}", value,
                                        "be a range (low, high), low <= high")
            object.__setattr__(self, f.name, (low, high))
        if self.mu is not None and self.mu[0] <= 0:
            raise InvalidValueError("Randomization.mu", self.mu, "stay positive")
        if self.payload is not None and self.payload[0] < 0:
            raise InvalidValueError("Randomization.payload", self.payload, "be non-negative [kg]")
        if self.stiffness_scale is not None and self.stiffness_scale[0] <= 0:
            raise InvalidValueError("Randomization.stiffness_scale", self.stiffness_scale, "be positive")

    @classmethod
    def nominal(cls) -> Randomization:
        """Nothing drawn: every quantity nominal."""
        return cls(None, None, None, None)

    @classmethod
    def of(cls, value: Randomization | bool | dict | None) -> Randomization:
        """``value`` as a Randomization: False or None nothing drawn, True the default ranges, a dict
        some fields (the others nominal), a Randomization itself."""
        if value is False or value is None:
            return cls.nominal()
        if value is True:
            return cls()
        if isinstance(value, Randomization):
            return value
        if isinstance(value, dict):
            names = [f.name for f in dataclasses.fields(cls)]
            unknown = sorted(set(value) - set(names))
            if unknown:
                raise InvalidValueError("randomize", value, f"have keys among {names}", message=(
                    f"randomize: unknown keys {unknown}; use {', '.join(names)}"))
            return dataclasses.replace(cls.nominal(), **value)
        raise TypeError(f"randomize must be a bool, a dict or a Randomization, got {type(value).__name__}")


@dataclass(frozen=True)
class EnvSettings:
    """Every knob of ``TwoWallClimb-v0``, each a constructor keyword of the environment.

    The defaults are the settings the shipped plans are climbed with; ``replace(**changes)`` gives
    a validated copy. Invalid values raise :class:`~climb_env.errors.InvalidValueError` (a
    ``planner.InvalidInputError``), naming the field and what it must be.
    """

    # --- the world and the control loop ----------------------------------------------------
    mu: float | None = None
    """Friction coefficient of every wall, overriding the terrain's (the plan is kept); None keeps
    the terrain's."""
    control_hz: float = 30.0
    """Control (environment step) rate [Hz]."""
    substeps: int = 8
    """Physics substeps per control step; the physics step is ``1 / (control_hz * substeps)`` [s]
    (1/240 s climbs the built-ins; 1/180 s too, with less margin on the angled walls; 1/120 s slips
    at once: see docs/ARCHITECTURE.md, Simulation)."""
    solver_iterations: int = 50
    """Iterations of PyBullet's contact solver per physics step (PyBullet's default, 50); with the
    friction anchor fewer make a step cheaper, without it (the default) the solver converges in fewer
    than 10 anyway (see docs/ARCHITECTURE.md, Simulation)."""
    friction_anchor: bool = False
    """Whether the toes carry PyBullet's friction anchor. Off, each toe touches a wall at one point
    (the paper's point contact); on, a toe's contact keeps up to four points, stale ones included,
    and the physics costs about 1.7x as much (docs/ARCHITECTURE.md, Simulation)."""
    timing: GaitTiming = GaitTiming()
    """The gait's phase durations and swing clearance: a :class:`GaitTiming`, or a dict of some of its
    fields (the others default); None: the defaults."""
    foothold_margin: float = FOOTHOLD_MARGIN
    """How far the executed footholds are kept inside their contact regions' edges [m]; why 2 cm:
    :data:`climb_env.gait.FOOTHOLD_MARGIN`."""
    randomize: Randomization = Randomization.nominal()
    """What each reset draws: False (nothing), True (the default :class:`Randomization` ranges),
    a dict of some of its fields, or a :class:`Randomization`; stored as a Randomization."""

    # --- how the commanded forces are realised (docs/ARCHITECTURE.md, Executed safety) --------
    measured_footholds: bool = True
    """Servo targets reach for where each toe on the wall stands, as measured, instead of where it
    was planned (:class:`climb_env.gait.GaitController`). Off, a few millimetres between the two
    put the internal forces anywhere: up to twice the commanded normal force on some toe."""
    gravity_compensation: bool = True
    """Servo set-points also hold each leg's own weight (the force model's legs are massless);
    off, the toes push up by the legs' weight and the body sits millimetres off its plan."""
    acceleration_feedforward: bool = True
    """The expert's and the safety filter's forces also accelerate the body along its planned
    path (``m a`` in the load of :meth:`TwoWallClimbEnv.measured_stance`); off, the body lags each
    push and the legs' restoring forces squeeze unevenly."""

    swing_rotation_correction: bool = True
    """The swinging toe follows its path in the world also when the body is turned off its plan
    (the body's turn in :meth:`climb_env.gait.GaitController.joint_targets`), not only when it is
    displaced, in the phases ``swing_turn_phases`` names. Off, a body pitched 1 deg lifts a toe
    0.6 m from its centre by ~1 cm, and a landing toe touches down off its foothold still moving
    (``band-5`` of ``terrain_suite(0)`` at its mu_min 0.5: least S_mu 1.27, the landing toe in its
    preload; 1.43 with it). On by default, for the landing only (docs/ARCHITECTURE.md, Executed
    safety)."""
    swing_turn_phases: tuple[str, ...] = ("approach", "preload")
    """The phases of the swinging leg in which ``swing_rotation_correction`` acts (names of
    :data:`climb_env.gait.PHASES`). The default corrects the landing: the toe lands where it was
    planned on the wall, while a leg lifting off and crossing over follows the body as without the
    correction; ``(*SWING_PHASES, "preload")``, the whole swing, cost the expert that knows
    neither the payload nor the friction more climbs under randomisation."""
    swing_turn_time_constant: float = 0.3
    """Time constant [s] of the low-pass on the body's measured turn that the swinging toe follows
    (:class:`climb_env.gait.TurnFilter`; 0: the turn as measured). Unfiltered, a body rocked by
    random stance forces swings the leg with it and the leg's inertia rocks it further."""

    known_servo_gains: bool = False
    """Set-points through the servos' actual P gains (``stiffness_scale`` of a randomised reset
    times the nominal ones), as on a robot whose servos were identified, instead of the planner's
    nominal gains. Off, a servo softer than modelled realises less torque than commanded, the body
    sinks below its plan and the forces land elsewhere (every failing obstacle draw of the
    robustness study had servos at 0.82-0.93 of nominal). Without randomisation the two agree.
    ``expert_knowledge="privileged"`` implies it."""
    estimate_servo_gains: bool = False
    """Set-points through the servos' gains identified online from the torques they report and
    their deflections (:class:`~climb_env.env.servo_gain_estimate.ServoGainEstimator`: one factor on
    the nominal gains, starting from 1 each episode), as on a robot that identifies its servos as it
    climbs: ``known_servo_gains`` without the oracle. Refused beside ``known_servo_gains`` or
    ``expert_knowledge="privileged"`` (they know the gains already)."""
    servo_gain_estimate_time: float = 0.5
    """The low-pass time constant of the identified servo gains [s]."""

    expert_tracks_plan: bool = True
    """The expert executes the plan: the forces of the plan's upcoming instant, projected onto the
    safe set at the measured stance (the nearest forces balancing the load there), instead of the
    force planner's optimum at the measured stance (which it still takes while a landing leg
    preloads, a stance the plan has no instant for). The optimum at a stance a few millimetres off
    the planned one puts the internal (squeeze) forces elsewhere: the normal forces commanded on
    the steps climb were 13 % off the plan at the 90th percentile (tracking: 0.1 %)."""
    expert_continuity: bool = True
    """Where the expert's loaded force planner finds no forces, it takes the safe forces nearest to
    those commanded now; off, the optimum of the plan's own force problem, which can be 70 N away
    from the last command at some toe (a neighbour unloads and slides)."""
    expert_fallback: str = "plan"
    """What the expert commands where no forces are safe at the measured stance (with
    ``expert_continuity``: none within the plan's S_mu, S_tau and normal-force floor near the forces
    commanded now): ``"plan"``, the plan's forces of the current instant (made for the planned
    stance, not balanced at the measured one), or ``"most-margin"``, the forces nearest those
    commanded now that miss the safe set by the least (the safety projection's answer when its set
    is empty: the cone, torque and floor violated by the least common amount). Only the obstacle
    under randomisation runs into it in the robustness study (3 of the privileged expert's 80
    climbs, 5 of the weighing one's, 2026-12-24); ``"most-margin"`` makes the privileged expert
    climb the one feasible draw it lost there (seed 12), and on the margin study's suite it raises
    the least S_mu of three feasible climbs, but below the planner's mu_min the plans climb less
    far with it (README, Executed safety): off by default."""
    force_tracking_gain: float = 0.0
    """Closed-loop force tracking (:class:`climb_env.gait.ForceTracking`): the fraction of each toe's
    force error (commanded minus measured) added per step to a correction of its next command; 0
    leaves the stiffness model's open loop."""
    force_tracking_limit: float = 40.0
    """Largest correction force tracking adds to a toe's command [N]."""

    replan: str | None = None
    """Online re-planning: ``"round"`` plans the remaining rounds' postures again from the measured
    state (body pose, the toes where they stand) at every round boundary, warm-started from the
    current plan (:func:`planner.replan_remaining`); None executes the plan made at the start."""
    replan_time_limit: float = 0.05
    """Wall-time limit of a re-plan's posture search [s]: the best plan found by then (the current
    plan's regions from the measured state at least) is taken, its gap in ``info["replan"]``."""

    projection_solver: str = "clarabel"
    """How the expert's and the safety filter's projections onto the safe set are solved
    (:data:`planner.PROJECTION_SOLVERS`): ``"clarabel"``, or ``"generated"``, a QOCO solver
    generated and compiled for each projection's sparsity pattern on first use (qocogen and a C
    compiler; Clarabel where it cannot be built): 130-150 µs a solve against Clarabel's 250-350,
    the forces within 0.002 N of Clarabel's but not bit for bit, which is why the studies' default
    stays Clarabel (docs/ARCHITECTURE.md, Solvers)."""

    expert_knowledge: str = "nominal"
    """What the expert and the safety filter know of a randomised episode: ``"nominal"`` (the walls'
    mu the environment was made with, the plan's payload and the servos' nominal gains: what a robot
    without friction or mass sensing knows, and what the S_mu margin is for) or ``"privileged"``
    (the drawn mu, payload and servo gains, the set-points computed through the latter as with
    ``known_servo_gains``: an upper bound, not a baseline) or ``"payload"`` (the drawn payload, the
    nominal mu and gains: a robot that weighs what it carries, told its weight) or ``"estimated"``
    (the nominal mu and gains and the payload weighed online from the measured contact forces,
    :class:`~climb_env.env.payload_estimate.PayloadEstimator`: that robot without the oracle).
    Without randomisation the first three are the same, and ``"estimated"`` differs from them by
    what the estimate is off."""

    payload_estimate_time: float = 1.0
    """The low-pass time constant of the ``"estimated"`` payload [s]: the contact forces' vertical
    sum, less the robot's own weight, averaged over about this long."""

    # --- the action --------------------------------------------------------------------------
    action_mode: str = "forces"
    """What an action is (:mod:`climb_env.env.action_modes`): ``"forces"`` (the contact forces, 18),
    ``"residual"`` (a correction to the expert's forces, 18) or ``"internal"`` (null-space
    coordinates of the equilibrium, 12: every action carries the load)."""
    residual_scale: float = 30.0
    """Force per unit of a residual action entry [N]."""
    internal_scale: float = 160.0
    """Force per unit of an internal action coordinate [N] (the expert's squeeze reaches ≈ 2.6 units of
    60 N on the parallel climb)."""
    normal_force_range: tuple[float, float] = (0.0, 160.0)
    """Normal force an action entry of -1 and +1 asks for [N]. The plans mostly stay below
    ≈ 120 N, but the force planner's optimum at the first push of a round reaches 160-190 N, and
    its re-solve at a measured six-leg stance up to ≈ 260 N; the expert is bounded to this range
    (see :meth:`TwoWallClimbEnv.expert_action`)."""
    tangent_force_max: float = 80.0
    """Tangential force an action entry of ±1 asks for, per tangent [N]."""
    expert_min_normal_force: float = 20.0
    """Least normal force the expert asks of a stance toe [N] where the force planner finds such
    forces (else it solves with the plan's own f_min). The paper's optimum often leaves a stance
    toe at 0-5 N; realised, such a toe carries a few newtons with a tangential force of the same
    size, and its measured S_mu drops to 1.1 on plans made at 1.8."""
    expert_realisation_margin: float = 3.0
    """A realisation margin in the expert's projections [N]: every force within this distance of a
    stance toe's commanded one keeps S_mu >= ``expert_realised_s_mu`` (a second cone per toe,
    :meth:`planner.ForceProjector.project`), dropped where it and the safe set do not meet. It
    matters on lightly loaded toes, where the plan leaves one below the 20 N floor: on the held-out
    ``obstacle-5`` of ``terrain_suite(5)`` at its mu_min 0.6 a toe commanded 4 N realised 6 N with
    3.2 N along the wall (S_mu 1.12); with 3 N it keeps 1.58. 0: none."""
    expert_realised_s_mu: float = 1.3
    """The safety factor the realisation margin keeps (the margin study's pass mark)."""
    expert_max_normal_force: float = 120.0
    """Largest normal force the expert asks of a stance toe [N] where the force planner finds such
    forces (else up to ``normal_force_range[1]``). The paper's objective trades normal force for
    torque margin and squeezes a six-leg stance with up to 160 N per toe; the stiffness model
    (eq. 1) has no term for the load itself, and so squeezed legs on servos 20 % softer than
    modelled buckle: the body sinks and falls (the parallel climb, ``stiffness_scale`` 0.8)."""

    # --- the reward ----------------------------------------------------------------------------
    progress_reward: float = 10.0
    """Reward for moving the body along the whole planned COM path."""
    slip_penalty: float = 100.0
    """Penalty per metre of loaded stance toe slip in a step (summed over the toes) [1/m]."""
    torque_soft_limit: float = 0.8
    """Fraction of tau_max above which servo torque is penalised."""
    torque_penalty: float = 1.0
    """Penalty per joint and unit of |tau| / tau_max above the soft limit."""
    effort_penalty: float = 1e-3
    """Penalty per unit of squared action at the stance legs."""

    # --- slip, cost and termination ------------------------------------------------------------
    slip_load: float = 5.0
    """Slip is measured on stance toes pressing with at least this normal force [N]: an unloaded
    toe carries nothing, and it slides with the smallest motion of the body (up to ≈ 15 mm on the
    steps climb) without any effect on the robot; its anchor follows it until it is loaded again."""
    slip_cost: float = 1e-3
    """A loaded stance toe moving more than this in one step is a safety violation (cost) [m]."""
    max_drop: float = 0.15
    """The episode ends when the body is this far below its planned height [m] ..."""
    max_tilt: float = math.radians(30.0)
    """... or tilted this much from its planned orientation [rad] ..."""
    max_slip: float = 0.03
    """... or a loaded stance toe has slid this far since it was loaded [m]."""

    def __post_init__(self) -> None:
        timing = GaitTiming() if self.timing is None else self.timing
        if isinstance(timing, dict):
            timing = dataclasses.replace(GaitTiming(), **timing)
        if not isinstance(timing, GaitTiming):
            raise TypeError(f"EnvSettings.timing must be a GaitTiming or a dict of its fields, got "
                            f"{type(timing).__name__}")
        object.__setattr__(self, "timing", timing)
        object.__setattr__(self, "randomize", Randomization.of(self.randomize))
        phases = self.swing_turn_phases
        if isinstance(phases, str) or not all(isinstance(p, str) and p in PHASES for p in phases):
            raise InvalidValueError("EnvSettings.swing_turn_phases", phases,
                                    f"be a sequence of phase names out of {', '.join(PHASES)}")
        object.__setattr__(self, "swing_turn_phases", tuple(phases))
        if self.action_mode not in ACTION_MODES:
            raise InvalidValueError("EnvSettings.action_mode", self.action_mode,
                                    f"be one of {', '.join(map(repr, ACTION_MODES))}")
        if self.expert_knowledge not in KNOWLEDGE:
            raise InvalidValueError("EnvSettings.expert_knowledge", self.expert_knowledge,
                                    f"be one of {', '.join(map(repr, KNOWLEDGE))}")
        if self.projection_solver not in PROJECTION_SOLVERS:
            raise InvalidValueError("EnvSettings.projection_solver", self.projection_solver,
                                    f"be one of {', '.join(map(repr, PROJECTION_SOLVERS))}")
        if self.expert_fallback not in EXPERT_FALLBACKS:
            raise InvalidValueError("EnvSettings.expert_fallback", self.expert_fallback,
                                    f"be one of {', '.join(map(repr, EXPERT_FALLBACKS))}")
        if self.replan not in REPLAN:
            raise InvalidValueError("EnvSettings.replan", self.replan,
                                    f"be one of {', '.join(map(repr, REPLAN))}")
        if self.estimate_servo_gains and (self.known_servo_gains or self.expert_knowledge == "privileged"):
            raise InvalidValueError("EnvSettings.estimate_servo_gains", self.estimate_servo_gains,
                                    "be False where the gains are known (known_servo_gains=True or "
                                    "expert_knowledge='privileged'): drop one of the two")
        if self.mu is not None:
            self._number("mu", lambda mu: mu > 0, "be a positive friction coefficient (None: the terrain's)")
        for name in ("substeps", "solver_iterations"):
            value = getattr(self, name)
            if not (isinstance(value, _NUMBER) and float(value).is_integer() and value >= 1):
                raise InvalidValueError(f"EnvSettings.{name}", value, "be a positive integer")
            object.__setattr__(self, name, int(value))
        low, high = self._range()
        for name, ok, requirement in (
                ("control_hz", lambda x: x > 0, "be positive [Hz]"),
                ("foothold_margin", lambda x: x >= 0, "be non-negative [m]"),
                ("tangent_force_max", lambda x: x > 0, "be positive [N]"),
                ("residual_scale", lambda x: x > 0, "be positive [N]"),
                ("force_tracking_gain", lambda x: 0 <= x <= 1, "be a fraction per step in [0, 1]"),
                ("force_tracking_limit", lambda x: x >= 0, "be non-negative [N]"),
                ("swing_turn_time_constant", lambda x: x >= 0, "be a non-negative time constant [s]"),
                ("replan_time_limit", lambda x: x > 0, "be positive [s]"),
                ("internal_scale", lambda x: x > 0, "be positive [N]"),
                ("expert_min_normal_force", lambda x: 0 <= x <= high,
                 f"be in [0, normal_force_range[1] = {high}] [N]"),
                ("expert_realisation_margin", lambda x: x >= 0, "be a non-negative force [N] (0: none)"),
                ("expert_realised_s_mu", lambda x: x >= 1, "be a safety factor >= 1"),
                ("expert_max_normal_force", lambda x: x > 0 and self.expert_min_normal_force <= x,
                 f"be positive and at least expert_min_normal_force = {self.expert_min_normal_force} [N]"),
                ("progress_reward", lambda x: x >= 0, "be non-negative"),
                ("slip_penalty", lambda x: x >= 0, "be non-negative (it is subtracted) [1/m]"),
                ("torque_soft_limit", lambda x: 0 <= x <= 1, "be a fraction of tau_max in [0, 1]"),
                ("torque_penalty", lambda x: x >= 0, "be non-negative (it is subtracted)"),
                ("effort_penalty", lambda x: x >= 0, "be non-negative (it is subtracted)"),
                ("slip_load", lambda x: x >= 0, "be non-negative [N]"),
                ("slip_cost", lambda x: x >= 0, "be non-negative [m]"),
                ("max_drop", lambda x: x > 0, "be positive [m]"),
                ("payload_estimate_time", lambda x: x > 0, "be a positive time constant [s]"),
                ("servo_gain_estimate_time", lambda x: x > 0, "be a positive time constant [s]"),
                ("max_tilt", lambda x: 0 < x <= math.pi, "be in (0, pi] [rad]"),
                ("max_slip", lambda x: x > 0, "be positive [m]")):
            self._number(name, ok, requirement)

    def _number(self, name: str, ok: Callable[[float], bool], requirement: str) -> None:
        """Check that field ``name`` is a finite number for which ``ok`` holds; store it as a float."""
        value = getattr(self, name)
        if not (isinstance(value, _NUMBER) and math.isfinite(value) and ok(value)):
            raise InvalidValueError(f"EnvSettings.{name}", value, requirement)
        object.__setattr__(self, name, float(value))

    def _range(self) -> tuple[float, float]:
        try:
            low, high = (float(v) for v in self.normal_force_range)
        except (TypeError, ValueError):
            low = high = math.nan
        if not (math.isfinite(low) and math.isfinite(high) and 0 <= low < high):
            raise InvalidValueError("EnvSettings.normal_force_range", self.normal_force_range,
                                    "be a range (low, high) [N] with 0 <= low < high")
        object.__setattr__(self, "normal_force_range", (low, high))
        return low, high

    def replace(self, **changes) -> EnvSettings:
        """These settings with ``changes`` (field names as keywords), validated; an unknown name
        raises ``TypeError`` listing the valid ones."""
        names = [f.name for f in dataclasses.fields(self)]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise TypeError(f"unknown setting(s) {unknown} of TwoWallClimb-v0; the environment takes "
                            f"scenario, plan, rounds, render_mode, settings and the EnvSettings fields "
                            f"{', '.join(names)}")
        return dataclasses.replace(self, **changes)
