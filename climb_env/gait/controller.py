"""Executes a :class:`~planner.ClimbPlan`'s gait in the simulator, one control step at a time.

The plan gives the robot's pose at each critical instant (the planner's gait instants); the controller
fills in the motion between them, on a fixed schedule of control steps:

* a **lift** instant (leg L in the air, body still) runs five phases for L: ``unload`` (the toe
  held while the commanded forces blend from the previous ones to the action's, L's to zero),
  ``retract`` (the toe backs off the wall along the normal), ``move`` (parallel to the wall, at a
  clearance above both footholds), ``approach`` (onto the new foothold) and ``preload`` (L is in
  stance again and the forces blend from those with L unloaded to the action's);
* a **push** instant moves the body from the previous instant's pose to this one's with all six
  toes held;
* ``settle`` holds the last pose for a moment at the end.

Commanded contact forces become servo targets through the stiffness model (the paper's δ_wall
commands; see docs/ARCHITECTURE.md, From a terrain to a motor command):
``q_des = q - k^-1 (J^T f + tau_g)`` (:func:`planner.joint_targets`), with ``q`` the IK of the toe
relative to the *planned* body pose at that step (so the legs' stiffness pulls the body back to
the plan), ``J`` the Jacobian there, ``f`` the force the wall should exert on the toe and
``tau_g`` the torque of the leg's own weight (:meth:`planner.Hexapod.gravity_torques`), which the
force model, with its massless legs, leaves out. The stance legs' forces come from outside (the
environment's action).

Where a toe stands matters as much: a toe's target is where it actually stands on the wall when
the caller passes the measured ``footholds``, not where it was planned. With a few millimetres
between the two, the legs' stiffness (1e4-1e5 N/m) puts internal (squeeze) forces anywhere, up
to twice the commanded normal force on some toe; the body's position error stays a common motion
of all legs, which only pulls the body back to its plan.

The blends matter too: with soft legs pressing on rigid walls, an unbalanced set of commanded
forces (a swing leg ramping alone while the others already carry the load without it) moves the
body until the forces balance, and the toes with the least load come off the walls. A blend of
two balanced sets is balanced at every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from climb_env.errors import InvalidValueError
from planner import (
    N_LEGS,
    ClimbPlan,
    Hexapod,
    UnreachableError,
    contact_frames,
    joint_targets,
    joint_torques,
    rotation_matrix,
)

PHASES = ("unload", "retract", "move", "approach", "preload", "push", "settle")
"""The phases of the schedule; ``Command.phase`` is one of them."""
SWING_PHASES = ("retract", "move", "approach")
"""Phases in which the swing leg is off the wall and exerts no force."""


@dataclass(frozen=True)
class GaitTiming:
    """Durations of the schedule's phases [s] and the swing clearance [m].

    Shorter phases climb faster but shake the robot harder: the body's inertia loads the toes
    during pushes, and a quick unload shifts load onto the other legs at once.
    """

    unload: float = 0.2
    """Swing leg's force ramp down to zero [s]."""
    retract: float = 0.15
    """Toe off the wall [s]."""
    move: float = 0.4
    """Toe from above the old foothold to above the new one [s]."""
    approach: float = 0.3
    """Toe onto the new foothold [s]: slow enough that it lands without sliding (at 0.15 s a landing
    toe met the wall with a tangential force 0.55 of its normal one)."""
    preload: float = 0.3
    """Swing leg's force ramp up to the planned force [s]."""
    push: float = 0.4
    """One body push (a sixth of a round's body motion) [s]."""
    settle: float = 0.5
    """Hold of the final pose before the plan counts as done [s]."""
    clearance: float = 0.04
    """How far the swinging toe moves off the wall, beyond the nearer of its two footholds [m]."""

    def __post_init__(self) -> None:
        for name in ("unload", "retract", "move", "approach", "preload", "push", "settle", "clearance"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InvalidValueError(f"GaitTiming.{name}", value, "be positive ([s], clearance [m])")


@dataclass(frozen=True)
class Segment:
    """One phase of the schedule: ``steps`` control steps from ``start`` on, within ``instant``."""

    instant: int
    phase: str
    start: int
    steps: int


@dataclass(frozen=True, eq=False)
class Command:
    """What the controller commands at one control step.

    Attributes:
        step: control step index since the start of the plan.
        instant: the plan instant being executed (the last one while settling).
        phase: one of :data:`PHASES`.
        phase_fraction: how much of the phase is done after this step, in (0, 1].
        progress: how much of the whole schedule is done after this step, in (0, 1].
        com: planned body position (the body origin, taken as the COM), (3,) [m].
        rotation_body_to_world: planned body orientation, (3, 3).
        toes: planned toe positions (the swing toe on its path), (6, 3) [m].
        in_stance: legs whose forces come from outside (the action), (6,) bool.
        swing_leg: the leg of a lift instant, -1 at a push or settle.
        normals: inward wall normals of the toes' footholds (the swing leg's new one from
            ``approach`` on), (6, 3).
        frames: contact frames (normal, t1, t2) of those footholds, (6, 3, 3).
    """

    step: int
    instant: int
    phase: str
    phase_fraction: float
    progress: float
    com: np.ndarray
    rotation_body_to_world: np.ndarray
    toes: np.ndarray
    in_stance: np.ndarray
    swing_leg: int
    normals: np.ndarray
    frames: np.ndarray


def _smooth(s: float) -> float:
    return 3 * s * s - 2 * s * s * s


class GaitController:
    """The schedule of a plan at a control period, and the servo targets at each of its steps.

    Args:
        plan: the climb to execute (its toes are the simulated sphere centres).
        hexapod: the robot model whose stiffness turns forces into targets (the planner's nominal
            servo gains, whatever the simulated ones are).
        control_dt: control period [s].
        timing: phase durations.

    Use :meth:`reset` before an episode, then per step :meth:`command` and :meth:`joint_targets`.
    The kinematics of each step (IK and Jacobians at the planned pose) depend only on the plan
    and the step, so they are computed once and cached.
    """

    def __init__(self, plan: ClimbPlan, hexapod: Hexapod, control_dt: float,
                 timing: GaitTiming | None = None, gravity_compensation: bool = True) -> None:
        if plan.n_instants == 0:
            raise InvalidValueError("plan", plan.status, "have gait instants to execute", message=(
                f"the plan has no gait instants to execute (status {plan.status}: {plan.reason})"))
        if not np.isfinite(control_dt) or control_dt <= 0:
            raise InvalidValueError("control_dt", control_dt, "be positive [s]")
        self.plan = plan
        self.hexapod = hexapod
        self.control_dt = float(control_dt)
        self.timing = timing if timing is not None else GaitTiming()
        self.gravity_compensation = bool(gravity_compensation)
        """Whether the set-points also hold each leg's own weight (module docstring)."""
        self.joint_stiffness = hexapod.params.joint_stiffness
        """The servo P gains the set-points are computed with, per joint of a leg (3,) [N m/rad]:
        the planner's nominal ones unless set (an environment that knows its servos' actual gains)."""
        self._rotations = np.array([rotation_matrix(rpy) for rpy in plan.instant_rpy])
        self.segments = self._schedule()
        self.n_steps = self.segments[-1].start + self.segments[-1].steps
        """Control steps from the start of the plan to the end of the settle phase."""
        self._segment_of_step = np.concatenate([np.full(s.steps, i) for i, s in enumerate(self.segments)])
        self._cache: dict[int, tuple[Command, np.ndarray, np.ndarray]] = {}
        self._last_frames: tuple[bytes, np.ndarray] | None = None  # (footholds' normals, their frames)
        self._swing_inverse: dict[int, np.ndarray] = {}  # inverse Jacobian of the swing leg per step
        self._gravity: dict[int, np.ndarray] = {}  # the legs' gravity torques at each step's pose
        self.reset(np.zeros((N_LEGS, 3)))

    # --- the schedule -------------------------------------------------------------------

    def _steps(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.control_dt)))

    def _schedule(self) -> list[Segment]:
        t, segments, start = self.timing, [], 0
        for k, kind in enumerate(self.plan.instant_kind):
            phases = ("unload", "retract", "move", "approach", "preload") if kind == "lift" else ("push",)
            for phase in phases:
                n = self._steps(getattr(t, phase))
                segments.append(Segment(k, phase, start, n))
                start += n
        segments.append(Segment(self.plan.n_instants - 1, "settle", start, self._steps(t.settle)))
        return segments

    def segment_at(self, step: int) -> Segment:
        """The phase of the schedule that control step ``step`` (0 <= step < n_steps) belongs to."""
        return self.segments[self._segment_of_step[step]]

    def instant_start(self, instant: int) -> int:
        """The first control step of ``instant``."""
        return next(s.start for s in self.segments if s.instant == instant)

    # --- per step -------------------------------------------------------------------------

    def reset(self, forces) -> None:
        """Start an episode; ``forces`` (6, 3) [N] are those the legs exert at the start (the
        first blend starts from them)."""
        self._last_forces = np.array(forces, dtype=float).reshape(N_LEGS, 3)
        self._blend_from, self._blend_segment = self._last_forces.copy(), None

    @property
    def last_forces(self) -> np.ndarray:
        """The forces the last :meth:`joint_targets` realised (after the blend; zero at lifted
        legs), or those given to :meth:`reset`, (6, 3) [N, wall on toe, world frame]."""
        return self._last_forces.copy()

    def command(self, step: int) -> Command:
        """The planned pose and phase at control step ``step`` (0 <= step < n_steps)."""
        return self._kinematics(step)[0]

    def joint_angles(self, step: int) -> np.ndarray:
        """The joint angles that put the planned toes of ``step`` at its planned body pose (IK),
        (6, 3) [rad]."""
        return self._kinematics(step)[1].copy()

    def _kinematics(self, step: int) -> tuple[Command, np.ndarray, np.ndarray]:
        cached = self._cache.get(step)
        if cached is None:
            cached = self._cache[step] = self._compute(step)
        return cached

    def _compute(self, step: int) -> tuple[Command, np.ndarray, np.ndarray]:
        if not 0 <= step < self.n_steps:
            raise InvalidValueError("step", step, f"be within the schedule [0, {self.n_steps})")
        plan = self.plan
        segment = self.segment_at(step)
        k, phase = segment.instant, segment.phase
        fraction = (step - segment.start + 1) / segment.steps
        s = _smooth(fraction)
        com, rotation = plan.instant_com[k], self._rotations[k]
        toes = plan.instant_toes[k].copy()
        swing = -1
        in_stance = np.ones(N_LEGS, dtype=bool)
        normals = plan.normals[k].copy()
        if phase == "push":
            before = max(k - 1, 0)
            com = plan.instant_com[before] + s * (plan.instant_com[k] - plan.instant_com[before])
            rpy = plan.instant_rpy[before] + s * (plan.instant_rpy[k] - plan.instant_rpy[before])
            rotation = rotation_matrix(rpy)
        elif phase != "settle":
            swing = int(plan.instant_leg[k])
            if phase != "preload":
                in_stance = plan.in_stance[k].copy()
            if phase in ("approach", "preload"):
                normals[swing] = plan.normals[k + 1, swing]
            toes[swing] = self._swing_point(k, swing, phase, s)
        try:
            q = self.hexapod.inverse_kinematics_legs(toes - com, rotation)
        except UnreachableError as err:
            if err.leg != swing:
                raise
            # A swing waypoint out of reach: keep the leg where the previous step had it.
            others = [leg for leg in range(N_LEGS) if leg != swing]
            q = np.empty((N_LEGS, 3))
            q[others] = self.hexapod.inverse_kinematics_legs(toes[others] - com, rotation, others)
            q[swing] = self._kinematics(step - 1)[1][swing] if step > 0 else plan.joint_angles[k, swing]
        jacobians = self.hexapod.jacobians(q, rotation)
        command = Command(step, k, phase, fraction, (step + 1) / self.n_steps, com, rotation, toes,
                          in_stance, swing, normals, self._frames(normals))
        return command, q, jacobians

    def _frames(self, normals: np.ndarray) -> np.ndarray:
        """The footholds' contact frames, once per set of footholds (they change where a leg lands,
        not from one step to the next)."""
        key = normals.tobytes()
        if self._last_frames is None or self._last_frames[0] != key:
            self._last_frames = (key, contact_frames(normals))
        return self._last_frames[1]

    def _swing_point(self, k: int, leg: int, phase: str, s: float) -> np.ndarray:
        """The swing toe's position: retract, move at a clearance, approach (module docstring)."""
        plan = self.plan
        start, end = plan.instant_toes[k, leg], plan.instant_toes[k + 1, leg]
        normal = plan.normals[k, leg] + plan.normals[k + 1, leg]
        normal /= np.linalg.norm(normal)
        level = max(normal @ start, normal @ end) + self.timing.clearance
        above_start = start + (level - normal @ start) * normal
        above_end = end + (level - normal @ end) * normal
        if phase == "unload":
            return start
        if phase == "retract":
            return start + s * (above_start - start)
        if phase == "move":
            return above_start + s * (above_end - above_start)
        if phase == "approach":
            return above_end + s * (end - above_end)
        return end  # preload

    def joint_targets(self, step: int, forces, body_error=None, footholds=None,
                      correction=None, body_turn=None) -> np.ndarray:
        """Servo targets at ``step`` realising ``forces`` (6, 3) [N, wall on toe, world frame] at the
        stance legs (a lifted leg's row is ignored: it exerts none). During ``unload`` and
        ``preload`` the commanded forces blend from those of the phase's first step to ``forces``
        (module docstring).

        ``body_error`` (3,) [m], the measured minus the planned body position, moves the swing
        leg's target so that its toe follows its path in the world, not relative to the planned
        body: otherwise each new foothold lands off by the body's error, the next equilibrium
        sits further off, and the error grows round after round. ``body_turn`` (3,) [rad, rotation
        vector, world frame], the body's turn from its planned orientation (measured, possibly
        low-pass filtered: :class:`climb_env.gait.TurnFilter`), corrects the swing toe for the turn
        as well, along the wall: the toe hangs 0.3-0.7 m from the body's centre, and a body pitched
        1 deg off its plan lifts it by ~1 cm.

        ``footholds`` (6, 3) [m, world frame], where each toe on the wall stands as measured (NaN
        rows: not known, the plan's), replaces the planned toes of the legs on the wall: the
        stance legs, and the swing leg while it unloads and once it has touched down in its
        preload.

        ``correction`` (6, 3) [N, world frame], a force tracker's (:mod:`climb_env.gait.tracking`), is
        added to the blended forces of the stance legs for the servos only: :attr:`last_forces` stays
        what was asked for, the reference the tracker compares the measured forces with.
        Returns (6, 3) [rad]."""
        command = self.command(step)
        forces = np.where(command.in_stance[:, None], np.asarray(forces, dtype=float), 0.0)  # a new array
        if command.phase in ("unload", "preload"):
            segment = self.segment_at(step)
            if step == segment.start or self._blend_segment is not segment:
                self._blend_from, self._blend_segment = self._last_forces.copy(), segment
            s = _smooth(command.phase_fraction)
            forces = self._blend_from + s * (forces - self._blend_from)
        self._last_forces = forces
        if correction is not None:
            forces = forces + np.where(command.in_stance[:, None], correction, 0.0)
        targets = self.targets_for(step, forces, self._standing_toes(command, footholds))
        if body_error is not None and command.swing_leg >= 0 and command.phase != "unload":
            # Off the wall the toe follows its path in the world; once on it (preload), the
            # correction fades out so that the leg joins the others' stiffness reference smoothly.
            fade = 1.0 - _smooth(command.phase_fraction) if command.phase == "preload" else 1.0
            leg, inverse = command.swing_leg, self._swing_inverse.get(step)
            if inverse is None:
                inverse = self._swing_inverse[step] = np.linalg.inv(self._kinematics(step)[2][leg])
            toe_error = np.asarray(body_error, dtype=float)
            if body_turn is not None:
                # where the turned body carries the toe (to first order), along the wall only: the
                # approach brings the toe onto the wall, and a correction along the normal decided
                # whether a landing toe touched it at all (one ended 0.2 mm short and the preload
                # loaded a toe in the air)
                shift = np.cross(np.asarray(body_turn, dtype=float), command.toes[leg] - command.com)
                normal = command.normals[leg]
                toe_error = toe_error + shift - (normal @ shift) * normal
            targets[leg] -= fade * (inverse @ toe_error)
        return targets

    def _standing_toes(self, command: Command, footholds) -> dict[int, np.ndarray] | None:
        """The toe targets that replace the plan's for the legs on the wall ({leg: (3,) [m]})."""
        if footholds is None:
            return None
        footholds = np.asarray(footholds, dtype=float)
        on_wall = command.in_stance.copy()
        swing, phase = command.swing_leg, command.phase
        if swing >= 0:
            on_wall[swing] = phase in ("unload", "preload")
        known = np.isfinite(footholds).all(axis=1)
        return {leg: footholds[leg] for leg in np.flatnonzero(on_wall & known).tolist()}

    def targets_for(self, step: int, forces, toes: dict[int, np.ndarray] | None = None) -> np.ndarray:
        """``q - k^-1 (J^T f + tau_g)`` at the planned pose of ``step`` for ``forces`` (6, 3) [N]
        as given (no blend, no state), (6, 3) [rad]. ``toes`` ({leg: (3,) [m], world frame}) moves
        those legs' toe targets (IK and Jacobian there); ``tau_g`` only with gravity compensation."""
        command, q, jacobians = self._kinematics(step)
        if toes:
            q, legs = q.copy(), list(toes)
            rotation = command.rotation_body_to_world
            try:
                q[legs] = self.hexapod.inverse_kinematics_legs(np.array(list(toes.values())) - command.com,
                                                               rotation, legs)
            except UnreachableError:  # a toe measured beyond reach: keep the plan's target there
                for leg, toe in toes.items():
                    try:
                        q[leg] = self.hexapod.inverse_kinematics(leg, toe - command.com, rotation)
                    except UnreachableError:
                        continue
            jacobians = self.hexapod.jacobians(q, rotation)
        torques = joint_torques(jacobians, forces)
        if self.gravity_compensation:
            torques = torques + self._gravity_torques(step)
        return joint_targets(q, torques, self.joint_stiffness)

    def _gravity_torques(self, step: int) -> np.ndarray:
        """The legs' gravity torques at the planned pose of ``step`` (cached: they depend on it only)."""
        torques = self._gravity.get(step)
        if torques is None:
            command, q, _ = self._kinematics(step)
            torques = self._gravity[step] = self.hexapod.gravity_torques(q, command.rotation_body_to_world)
        return torques

    def planned_acceleration(self, step: int) -> np.ndarray:
        """The planned body's acceleration at ``step``, (3,) [m/s^2]: the second difference of the
        planned centre of mass over the steps around it (zero at the ends of the schedule)."""
        if not 0 < step < self.n_steps - 1:
            return np.zeros(3)
        before, now, after = (self.command(k).com for k in (step - 1, step, step + 1))
        return (after - 2.0 * now + before) / self.control_dt**2
