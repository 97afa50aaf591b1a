"""The PyBullet backend: the hexapod between the walls of a :class:`~planner.Terrain`.

:class:`ClimbSim` owns one PyBullet client (DIRECT, or GUI for a human to watch) and passes its id
on every call; there is no global client. It builds the walls from ``Terrain.boxes`` (a toe radius
behind the contact regions, :mod:`climb_env.sim.walls`), loads the URDF generated from the
robot's :class:`~planner.HexapodParams`, and runs the servos as an explicit PD torque
``tau = kp (q_des - q) - kd qdot``, clipped to ``±tau_max``, applied on every substep (the default
motors are disabled; a torque command lasts one ``stepSimulation``). Why these choices: see
docs/ARCHITECTURE.md, Simulation.

Frames and units: world z up, SI units (docs/ARCHITECTURE.md, Frames). Arrays per leg have shape
(6, ...) in the leg order ``LF, LM, LB, RF, RM, RB``; joint arrays are (6, 3) (coxa, femur,
tibia). Contact forces are the forces the wall exerts **on** each toe, in the world frame. Toe
positions are the centres of the toe spheres, which are the planner's toe points: planned toe
positions are exactly simulated sphere centres.

Friction: PyBullet multiplies the two bodies' lateral friction coefficients, so the toes get
:data:`TOE_FRICTION` and each wall box ``mu / TOE_FRICTION``, where ``mu`` is the friction of the
contact regions lying on that box.
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile

import numpy as np
import pybullet as pb

from climb_env.errors import InvalidValueError
from climb_env.sim.display import NO_DISPLAY, display_available
from climb_env.sim.readout import BodyState, Readout, ToeContacts
from climb_env.sim.urdf import hexapod_urdf, joint_names, toe_link_names
from climb_env.sim.walls import wall_friction, wall_offsets
from planner import N_LEGS, HexapodParams, Terrain, checked_array

TOE_FRICTION = 1.0
"""Lateral friction coefficient of the toe spheres; the walls carry ``mu / TOE_FRICTION``."""
ROLLING_FRICTION = 0.0
"""Rolling and spinning friction of toes and walls (at most 0.005; see docs/ARCHITECTURE.md,
Simulation). Zero: the toe is
welded to the tibia, so it cannot roll, and any non-zero value adds rolling and spinning
constraints to every contact, which made ``stepSimulation`` 2.7x slower here."""
LEG_FRICTION = 0.5
"""Lateral friction of the non-toe links (legs and body), should they touch a wall."""
N_JOINTS = 3 * N_LEGS


def _joint_array(value, name: str) -> np.ndarray:
    """``value`` as a new (6, 3) float array, checked for shape and finiteness."""
    array = np.array(value, dtype=float)
    if array.shape != (N_LEGS, 3):
        raise InvalidValueError(name, array.shape, "have shape (6, 3) (legs LF..RB x coxa/femur/tibia)")
    if not math.isfinite(np.add.reduce(array, axis=None)):  # one sum: cheaper than isfinite on every entry
        raise InvalidValueError(name, array.tolist(), "be finite (it contains NaN or inf)")
    return array


def _body_state(data: np.ndarray) -> BodyState:
    """The body state of the 22 values of ``ClimbSim._body_values``, as views of ``data``."""
    return BodyState(data[0:3], data[3:7], data[13:22].reshape(3, 3), data[7:10], data[10:13])


def quaternion_from_matrix(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    m = rotation
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        w, x, y, z = s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4
    q = np.array([x, y, z, w])
    return tuple(q / np.linalg.norm(q))


class ClimbSim:
    """The hexapod and the walls of one terrain in one PyBullet client.

    Args:
        terrain: the walls; one static box per ``terrain.boxes``.
        params: the robot (default :class:`HexapodParams`); the URDF is generated from it.
        time_step: physics substep [s]; 1/240 s works, 1/120 s slips (docs/ARCHITECTURE.md, Simulation).
        substeps: physics substeps per control step (:meth:`step`).
        solver_iterations: iterations of PyBullet's contact solver per substep (its default: 50).
        friction_anchor: whether the toes carry PyBullet's friction anchor (``frictionAnchor``). Off
            (the default), a toe touches a wall at one point, the paper's point contact; on, its
            contact manifold keeps up to four points, old ones included (a small patch), and the
            physics costs about 1.7x as much (docs/ARCHITECTURE.md, Simulation).
        gui: open a PyBullet GUI window instead of a headless DIRECT client (one per process).

    The servo gains start at ``params.joint_stiffness`` and ``params.joint_damping``; change them
    with :meth:`set_gains`. Use :meth:`reset` before the first :meth:`step`.
    """

    def __init__(self, terrain: Terrain, params: HexapodParams | None = None, *,
                 time_step: float = 1.0 / 240.0, substeps: int = 8, solver_iterations: int = 50,
                 friction_anchor: bool = False, gui: bool = False) -> None:
        if not (np.isfinite(time_step) and time_step > 0):
            raise InvalidValueError("time_step", time_step, "be a positive number of seconds")
        if int(substeps) != substeps or substeps < 1:
            raise InvalidValueError("substeps", substeps, "be a positive integer")
        if int(solver_iterations) != solver_iterations or solver_iterations < 1:
            raise InvalidValueError("solver_iterations", solver_iterations, "be a positive integer")
        self.solver_iterations = int(solver_iterations)
        self.friction_anchor = bool(friction_anchor)
        self.params = params if params is not None else HexapodParams()
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        self.gui = bool(gui)
        self._client = -1
        if gui and not display_available():
            raise InvalidValueError("gui", True, "be False without a display", message=NO_DISPLAY)
        self._client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self._client < 0:
            raise RuntimeError("PyBullet could not connect" + (
                " a GUI (only one GUI client per process; is a display available?)" if gui else ""))
        try:
            self._build_world(terrain)
        except BaseException:
            self.close()
            raise
        self.time = 0.0
        """Simulated time since the end of the last :meth:`reset` [s]."""

    # --- construction -------------------------------------------------------------------

    def _build_world(self, terrain: Terrain) -> None:
        c = self._client
        pb.setPhysicsEngineParameter(fixedTimeStep=self.time_step, numSubSteps=0,
                                     numSolverIterations=self.solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        pb.setGravity(0.0, 0.0, -self.params.gravity, physicsClientId=c)
        if self.gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=c)

        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "hexapod.urdf")
            with open(path, "w") as f:
                f.write(hexapod_urdf(self.params))
            self._robot = pb.loadURDF(path, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)

        by_joint, by_link = {}, {}
        for j in range(pb.getNumJoints(self._robot, physicsClientId=c)):
            info = pb.getJointInfo(self._robot, j, physicsClientId=c)
            by_joint[info[1].decode()] = j
            by_link[info[12].decode()] = j
        self._joint_ids = tuple(by_joint[name] for name in joint_names())
        self._toe_ids = [by_link[name] for name in toe_link_names()]
        self._toe_of_link = {link: leg for leg, link in enumerate(self._toe_ids)}

        # Default motors off: the PD torque below is the only actuation.
        pb.setJointMotorControlArray(self._robot, self._joint_ids, pb.VELOCITY_CONTROL,
                                     forces=[0.0] * N_JOINTS, physicsClientId=c)
        for link in [-1, *range(pb.getNumJoints(self._robot, physicsClientId=c))]:
            pb.changeDynamics(self._robot, link, lateralFriction=LEG_FRICTION, rollingFriction=0.0,
                              spinningFriction=0.0, restitution=0.0, linearDamping=0.0,
                              angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
        for link in self._toe_ids:
            pb.changeDynamics(self._robot, link, lateralFriction=TOE_FRICTION,
                              rollingFriction=ROLLING_FRICTION, spinningFriction=ROLLING_FRICTION,
                              frictionAnchor=int(self.friction_anchor), physicsClientId=c)

        self._kp = np.tile(np.asarray(self.params.joint_stiffness, dtype=float), N_LEGS)
        self._kd = np.full(N_JOINTS, float(self.params.joint_damping))
        self._tau_max = float(self.params.tau_max)
        self._targets = np.zeros(N_JOINTS)
        self._torque_history: list[list[float]] = []
        self._torque_array: tuple | None = None   # (history, its length, as an array): _torques()
        self._joint_state_cache: tuple | None = None  # joint states after the last substep
        self._hold = None
        self._push: list | None = None   # [force (3,) world frame [N], control steps left]
        self._walls: list[int] = []
        self.set_terrain(terrain)

    def set_terrain(self, terrain: Terrain, widen: float = 0.0) -> None:
        """Replace the walls by those of ``terrain`` (the robot stays); call :meth:`reset` after.

        Every box carrying contact regions is moved outward by ``params.toe_radius`` (module
        docstring) plus ``widen`` [m]: ``widen`` > 0 makes the gap ``2 widen`` wider than planned
        (randomisation); the planned toe points then lie ``widen`` in front of the faces.
        """
        if not isinstance(terrain, Terrain):
            raise TypeError(f"terrain must be a planner.Terrain, got {type(terrain).__name__}")
        if not terrain.boxes:
            raise InvalidValueError("terrain.boxes", (), "not be empty", message=(
                f"terrain {terrain.name!r} has no boxes: the simulator has nothing to build walls from; "
                "add a Box behind each contact region"))
        c = self._client
        for body in self._walls:
            pb.removeBody(body, physicsClientId=c)
        self._walls = []
        if not np.isfinite(widen):
            raise InvalidValueError("widen", widen, "be a finite distance [m]")
        offsets = wall_offsets(terrain, self.params.toe_radius + float(widen))
        for box, mu, offset in zip(terrain.boxes, wall_friction(terrain), offsets, strict=True):
            half = box.half_extents.tolist()
            collision = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.75, 0.7, 0.6, 1.0],
                                          physicsClientId=c)
            orientation = pb.getQuaternionFromEuler([0.0, 0.0, box.yaw])
            body = pb.createMultiBody(0.0, collision, visual, (box.center + offset).tolist(), orientation,
                                      physicsClientId=c)
            pb.changeDynamics(body, -1, lateralFriction=mu / TOE_FRICTION, rollingFriction=ROLLING_FRICTION,
                              spinningFriction=ROLLING_FRICTION, restitution=0.0, physicsClientId=c)
            self._walls.append(body)
        self.terrain = terrain
        self.widen = float(widen)
        # A state with no contact history: reset() starts from it, so that a reset does not depend
        # on the episodes before it (Bullet warm-starts its contact solver from cached impulses).
        if getattr(self, "_clean_state", None) is not None:
            pb.removeState(self._clean_state, physicsClientId=c)
        self._clean_state = pb.saveState(physicsClientId=c)

    def set_wall_friction(self, mu: float) -> None:
        """Give every wall the friction coefficient ``mu`` with the toes (e.g. to randomise it)."""
        if not (np.isfinite(mu) and mu > 0):
            raise InvalidValueError("mu", mu, "be a positive friction coefficient")
        for body in self._walls:
            pb.changeDynamics(body, -1, lateralFriction=mu / TOE_FRICTION, physicsClientId=self._client)

    # --- configuration ------------------------------------------------------------------

    def set_gains(self, kp=None, kd=None) -> None:
        """Servo gains: ``kp`` [N m/rad] and ``kd`` [N m s/rad], scalars, (3,) per joint kind or (6, 3).

        Without the rotor inertia kd >= 1.5 oscillated at 1/240 s (docs/ARCHITECTURE.md, Simulation).
        The planner's stiffness model assumes ``kp`` equals
        ``params.joint_stiffness``; change one without the other only on purpose (randomisation).
        """
        for value, name in ((kp, "kp"), (kd, "kd")):
            if value is None:
                continue
            array = np.broadcast_to(np.asarray(value, dtype=float), (N_LEGS, 3)).reshape(N_JOINTS).copy()
            if not np.all(np.isfinite(array)) or np.any(array < 0):
                raise InvalidValueError(name, value, "be finite and non-negative")
            setattr(self, f"_{name}", array)

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Current servo gains (kp, kd), each (6, 3)."""
        return self._kp.reshape(N_LEGS, 3).copy(), self._kd.reshape(N_LEGS, 3).copy()

    def set_body_mass(self, mass: float) -> None:
        """Set the body link's mass [kg] (e.g. add a payload); its inertia scales with it."""
        if not (np.isfinite(mass) and mass > 0):
            raise InvalidValueError("mass", mass, "be positive [kg]")
        info = pb.getDynamicsInfo(self._robot, -1, physicsClientId=self._client)
        scale = mass / info[0]
        pb.changeDynamics(self._robot, -1, mass=mass,
                          localInertiaDiagonal=[scale * i for i in info[2]], physicsClientId=self._client)

    def total_mass(self) -> float:
        """Mass of the simulated robot, body and all links [kg]."""
        c = self._client
        links = range(-1, pb.getNumJoints(self._robot, physicsClientId=c))
        return float(sum(pb.getDynamicsInfo(self._robot, j, physicsClientId=c)[0] for j in links))

    # --- reset ------------------------------------------------------------------------------

    def reset(self, body_position, rotation_body_to_world, joint_angles, joint_targets=None, *,
              ramp_time: float = 0.2, release_time: float = 0.1) -> None:
        """Put the robot at a pose and bring the servos to their targets without a jolt.

        The simulation first returns to the state saved when the walls were built (no contact
        history), so the same reset gives the same run whatever ran before it.

        The body is teleported to the pose with the joints at ``joint_angles`` and zero velocity,
        held there by a fixed constraint while the servo targets ramp from ``joint_angles`` to
        ``joint_targets`` and gravity from 0 to g (the preload builds up against the walls before
        the legs' weight pulls them off), then released gradually. The toes should be at the
        walls: their centres on the terrain's contact regions (module docstring).

        Args:
            body_position: body origin in the world frame, (3,) [m].
            rotation_body_to_world: body orientation, (3, 3).
            joint_angles: joint angles, (6, 3) [rad].
            joint_targets: servo set-points after the reset, (6, 3) [rad]; default ``joint_angles``
                (no preload). The planner's ``q - k^-1 J^T f`` realises contact forces f.
            ramp_time: duration of the target ramp, base held [s].
            release_time: duration over which the hold is released [s].
        """
        c = self._client
        position = checked_array(body_position, (3,), "body_position")
        rotation = checked_array(rotation_body_to_world, (3, 3), "rotation_body_to_world")
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
            raise InvalidValueError("rotation_body_to_world", rotation.tolist(),
                                    "be a rotation matrix (orthonormal, det +1)")
        start = _joint_array(joint_angles, "joint_angles").reshape(N_JOINTS)
        end = start if joint_targets is None else (
            _joint_array(joint_targets, "joint_targets").reshape(N_JOINTS))
        if ramp_time < 0 or release_time < 0:
            raise InvalidValueError("ramp_time and release_time", (ramp_time, release_time),
                                    "be non-negative [s]")

        self._remove_hold()
        self._push = None
        pb.restoreState(self._clean_state, physicsClientId=c)
        self.sync()
        orientation = quaternion_from_matrix(rotation)
        pb.resetBasePositionAndOrientation(self._robot, position.tolist(), orientation, physicsClientId=c)
        pb.resetBaseVelocity(self._robot, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
        for joint, angle in zip(self._joint_ids, start, strict=True):
            pb.resetJointState(self._robot, joint, float(angle), 0.0, physicsClientId=c)

        weight = self.total_mass() * self.params.gravity
        hold_force = 20.0 * weight
        self._hold = pb.createConstraint(self._robot, -1, -1, -1, pb.JOINT_FIXED, [0.0, 0.0, 0.0],
                                         [0.0, 0.0, 0.0], position.tolist(), [0.0, 0.0, 0.0, 1.0],
                                         orientation, physicsClientId=c)
        pb.changeConstraint(self._hold, maxForce=hold_force, physicsClientId=c)
        # Gravity ramps with the preload, so that no leg sags off the wall before it presses on it.
        g = self.params.gravity
        n_ramp = int(round(ramp_time / self.time_step))
        for i in range(n_ramp):
            s = (i + 1) / n_ramp
            smooth = 3 * s**2 - 2 * s**3
            self._targets = start + smooth * (end - start)
            pb.setGravity(0.0, 0.0, -g * smooth, physicsClientId=c)
            self._run_substeps(1)
        pb.setGravity(0.0, 0.0, -g, physicsClientId=c)
        self._targets = end.copy()
        n_release = int(round(release_time / self.time_step))
        for i in range(n_release):
            pb.changeConstraint(self._hold, maxForce=hold_force * (1 - (i + 1) / n_release) ** 2,
                                physicsClientId=c)
            self._run_substeps(1)
        self._remove_hold()
        self._torque_history = []
        self.time = 0.0

    def _remove_hold(self) -> None:
        if self._hold is not None:
            pb.removeConstraint(self._hold, physicsClientId=self._client)
            self._hold = None

    # --- stepping -------------------------------------------------------------------------

    def set_joint_targets(self, joint_targets) -> None:
        """Servo set-points q_des for the following steps, (6, 3) [rad]."""
        self._targets = _joint_array(joint_targets, "joint_targets").reshape(N_JOINTS)

    @property
    def joint_targets(self) -> np.ndarray:
        """Current servo set-points, (6, 3) [rad]."""
        return self._targets.reshape(N_LEGS, 3).copy()

    def push(self, force, steps: int) -> None:
        """Push the body with ``force`` (3,) [N, world frame] at its centre of mass during the next
        ``steps`` control steps (a disturbance); :meth:`reset` ends a push."""
        force = np.asarray(force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise InvalidValueError("force", force, "be three finite numbers [N]")
        if not isinstance(steps, (int, np.integer)) or steps < 0:
            raise InvalidValueError("steps", steps, "be a non-negative number of control steps")
        self._push = [force.tolist(), int(steps)] if steps else None

    def _run_substeps(self, n: int) -> None:
        """``n`` physics substeps, each with the PD torque computed from the joint state before it.

        The hot loop of the simulator. The joint state read after each substep serves the next
        one (and :meth:`joint_states`), so a control step makes ``substeps`` reads and writes in
        all; plain Python floats on cached locals are ~3x cheaper than numpy on 18 joints here.
        """
        c, robot, ids = self._client, self._robot, self._joint_ids
        gains = tuple(zip(self._kp.tolist(), self._kd.tolist(), self._targets.tolist(), strict=True))
        limit = self._tau_max
        # Looked up per call, not at import, so that a wrapped pb.stepSimulation (bench/env_step.py) is used.
        get_states, set_motors, step = pb.getJointStates, pb.setJointMotorControlArray, pb.stepSimulation
        torque_mode = pb.TORQUE_CONTROL
        history = self._torque_history
        states = self._joint_state_cache if self._joint_state_cache is not None else get_states(robot, ids, c)
        push = self._push
        if push is not None:
            push[1] -= 1
            if push[1] <= 0:
                self._push = None
        for _ in range(n):
            if push is not None:   # Bullet clears external forces after every stepSimulation
                at = pb.getBasePositionAndOrientation(robot, physicsClientId=c)[0]
                pb.applyExternalForce(robot, -1, push[0], at, pb.WORLD_FRAME, physicsClientId=c)
            tau = []
            for (kp, kd, target), state in zip(gains, states):
                value = kp * (target - state[0]) - kd * state[1]
                tau.append(limit if value > limit else (-limit if value < -limit else value))
            set_motors(robot, ids, torque_mode, forces=tau, physicsClientId=c)
            step(c)
            history.append(tau)
            states = get_states(robot, ids, c)
        self._joint_state_cache = states

    def sync(self) -> None:
        """Forget the cached joint state: call it after changing the PyBullet state directly
        (``restoreState``, ``resetJointState`` through :attr:`client_id`)."""
        self._joint_state_cache = None

    def step(self) -> None:
        """One control step: ``substeps`` physics substeps, each with a fresh PD torque."""
        self._torque_history = []
        self._run_substeps(self.substeps)
        self.time += self.substeps * self.time_step

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.substeps * self.time_step

    # --- readout ------------------------------------------------------------------------------

    def readout(self) -> Readout:
        """The body, joints, toes, contacts and peak torque now: what a control step's caller reads,
        from one query of each and a single array conversion. Right after the physics substeps
        every numpy call costs several µs; this saves ≈ 30 µs a step over the methods one by one."""
        body = self._body_values()
        states = self._current_joint_states()
        q, qdot = [s[0] for s in states], [s[1] for s in states]
        toes = self._toe_values()
        normal_and_friction, points, touching, other = self._contact_sums()
        # One sum is finite exactly when each value is (they are far from overflowing).
        finite = math.isfinite(sum(body[0:3]) + sum(body[10:13]) + sum(q) + sum(qdot) + sum(toes)
                               + sum(normal_and_friction))
        data = np.array(body + q + qdot + toes + normal_and_friction + points)
        # After the body's 22 values, 36 rows of 3: q, qdot, toes, normal, friction, points (6 each).
        rows = data[22:].reshape(6 * N_LEGS, 3)
        contacts = ToeContacts(rows[18:24], rows[24:30], np.array(touching), rows[30:36], other)
        return Readout(_body_state(data), rows[0:6], rows[6:12], rows[12:18], contacts, self.peak_torque,
                       finite)

    def body_state(self) -> BodyState:
        """Pose and velocity of the body now."""
        return _body_state(np.array(self._body_values()))

    def _body_values(self) -> list[float]:
        """Body position, orientation, linear and angular velocity and rotation matrix (row-major),
        22 floats in that order."""
        c, robot = self._client, self._robot
        position, orientation = pb.getBasePositionAndOrientation(robot, c)
        linear, angular = pb.getBaseVelocity(robot, c)
        return [*position, *orientation, *linear, *angular, *pb.getMatrixFromQuaternion(orientation, c)]

    def joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles [rad] and velocities [rad/s] now, each (6, 3)."""
        states = self._current_joint_states()
        both = np.array([s[0] for s in states] + [s[1] for s in states]).reshape(2, N_LEGS, 3)
        return both[0], both[1]

    def _current_joint_states(self) -> list:
        """PyBullet's joint states now (those read after the last substep, if still valid)."""
        states = self._joint_state_cache
        if states is None:
            states = pb.getJointStates(self._robot, self._joint_ids, physicsClientId=self._client)
        return states

    @property
    def applied_torques(self) -> np.ndarray:
        """Servo torques applied during the last substep, (6, 3) [N m]."""
        if not self._torque_history:
            return np.zeros((N_LEGS, 3))
        return np.array(self._torque_history[-1]).reshape(N_LEGS, 3)

    @property
    def mean_torques(self) -> np.ndarray:
        """Servo torques averaged over the substeps of the last control step, (6, 3) [N m]."""
        if not self._torque_history:
            return np.zeros((N_LEGS, 3))
        torques = self._torques()
        return (torques.sum(axis=0) / len(torques)).reshape(N_LEGS, 3)   # np.mean's arithmetic

    @property
    def peak_torques(self) -> np.ndarray:
        """Largest |torque| of each joint over the substeps of the last control step, (6, 3) [N m]."""
        if not self._torque_history:
            return np.zeros((N_LEGS, 3))
        return self._abs_torques().max(axis=0).reshape(N_LEGS, 3)

    @property
    def peak_torque(self) -> float:
        """Largest |torque| of any joint over the substeps of the last control step [N m]
        (``peak_torques.max()`` without the per-joint array)."""
        if not self._torque_history:
            return 0.0
        return float(np.maximum.reduce(self._abs_torques(), axis=None))

    def _abs_torques(self) -> np.ndarray:
        """|torque| of every joint at every substep of the last control step, (substeps, 18) [N m]."""
        return np.abs(self._torques())

    def _torques(self) -> np.ndarray:
        """Torque of every joint at every substep of the last control step, (substeps, 18) [N m]:
        converted once per control step, however many of the properties above read it."""
        history, cached = self._torque_history, self._torque_array
        if cached is None or cached[0] is not history or cached[1] != len(history):
            flat = np.fromiter(itertools.chain.from_iterable(history), float, len(history) * N_JOINTS)
            cached = self._torque_array = (history, len(history), flat.reshape(len(history), N_JOINTS))
        return cached[2]

    def toe_positions(self) -> np.ndarray:
        """Centres of the toe spheres in the world frame, (6, 3) [m]."""
        return np.array(self._toe_values()).reshape(N_LEGS, 3)

    def _toe_values(self) -> list[float]:
        states = pb.getLinkStates(self._robot, self._toe_ids, computeForwardKinematics=1,
                                  physicsClientId=self._client)
        return [v for s in states for v in s[4]]

    def toe_velocities(self) -> np.ndarray:
        """Velocities of the toe centres in the world frame, (6, 3) [m/s]."""
        states = pb.getLinkStates(self._robot, self._toe_ids, computeLinkVelocity=1,
                                  computeForwardKinematics=1, physicsClientId=self._client)
        return np.array([s[6] for s in states])

    def toe_contacts(self) -> ToeContacts:
        """Contact forces the walls exerted on the toes during the last substep (world frame)."""
        normal_and_friction, points, touching, other = self._contact_sums()
        data = np.array(normal_and_friction + points).reshape(3, N_LEGS, 3)
        return ToeContacts(data[0], data[1], np.array(touching), data[2], other)

    def _contact_sums(self) -> tuple[list[float], list[float], list[bool], int]:
        """The walls' contact points on the robot summed per toe, as flat leg-major lists: the
        normal forces then the friction forces (36), the contact points weighted by normal force
        (18, NaN without contact), which toes touch (6), and the points on non-toe links."""
        # Accumulated in plain Python: numpy on 3-vectors per contact point costs 15x the query.
        forces, points, totals = [0.0] * (6 * N_LEGS), [0.0] * (3 * N_LEGS), [0.0] * N_LEGS
        touching = [False] * N_LEGS
        other = 0
        toe_of_link, robot = self._toe_of_link, self._robot
        for point in pb.getContactPoints(bodyA=robot, physicsClientId=self._client):
            leg = toe_of_link.get(point[3])
            if leg is None:
                if point[2] != robot:
                    other += 1
                continue
            touching[leg] = True
            # contactNormalOnB points from the wall (B) to the toe (A): the normal force on A.
            force, (nx, ny, nz), (px, py, pz) = point[9], point[7], point[6]
            f1, (ax, ay, az), f2, (bx, by, bz) = point[10], point[11], point[12], point[13]
            n, f = 3 * leg, 3 * (N_LEGS + leg)
            forces[n] += force * nx
            forces[n + 1] += force * ny
            forces[n + 2] += force * nz
            forces[f] += f1 * ax + f2 * bx
            forces[f + 1] += f1 * ay + f2 * by
            forces[f + 2] += f1 * az + f2 * bz
            points[n] += force * px
            points[n + 1] += force * py
            points[n + 2] += force * pz
            totals[leg] += force
        nan = float("nan")
        for leg, total in enumerate(totals):
            n = 3 * leg
            points[n:n + 3] = ([points[n] / total, points[n + 1] / total, points[n + 2] / total]
                               if total > 0 else [nan, nan, nan])
        return forces, points, touching, other

    # --- rendering ------------------------------------------------------------------------------

    def render(self, width: int = 320, height: int = 240, distance: float = 2.2, yaw: float = 0.0,
               pitch: float = -20.0) -> np.ndarray:
        """An RGB image of the scene looking at the body, (height, width, 3) uint8.

        Headless clients use ``ER_TINY_RENDERER`` (≈ 30 ms at 320x240); a GUI client renders with
        OpenGL. ``yaw`` and ``pitch`` [deg] place the camera around the body (yaw 0: in front, +y).
        """
        c = self._client
        target, _ = pb.getBasePositionAndOrientation(self._robot, physicsClientId=c)
        view = pb.computeViewMatrixFromYawPitchRoll(target, distance, yaw + 180.0, pitch, 0.0, 2,
                                                    physicsClientId=c)
        projection = pb.computeProjectionMatrixFOV(60.0, width / height, 0.05, 20.0, physicsClientId=c)
        renderer = pb.ER_BULLET_HARDWARE_OPENGL if self.gui else pb.ER_TINY_RENDERER
        _, _, rgba, _, _ = pb.getCameraImage(width, height, view, projection, renderer=renderer,
                                             physicsClientId=c)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def follow_camera(self, distance: float = 2.2, yaw: float = 0.0, pitch: float = -20.0) -> None:
        """Point the GUI window's camera at the body (no effect on a DIRECT client)."""
        if self.gui:
            target, _ = pb.getBasePositionAndOrientation(self._robot, physicsClientId=self._client)
            pb.resetDebugVisualizerCamera(distance, yaw + 180.0, pitch, target, physicsClientId=self._client)

    # --- ids and lifetime -------------------------------------------------------------------------

    @property
    def client_id(self) -> int:
        """The PyBullet physics client id this simulator owns (-1 once closed)."""
        return self._client

    @property
    def robot_id(self) -> int:
        """PyBullet body id of the robot."""
        return self._robot

    @property
    def joint_ids(self) -> tuple[int, ...]:
        """PyBullet joint indices of the 18 servos, leg-major (coxa, femur, tibia per leg)."""
        return self._joint_ids

    @property
    def toe_link_ids(self) -> tuple[int, ...]:
        """PyBullet link indices of the six toe spheres, in leg order."""
        return tuple(self._toe_ids)

    @property
    def wall_ids(self) -> tuple[int, ...]:
        """PyBullet body ids of the walls, in the order of ``terrain.boxes``."""
        return tuple(self._walls)

    def close(self) -> None:
        """Disconnect the PyBullet client; safe to call twice."""
        if self._client >= 0:
            if pb.isConnected(self._client):
                pb.disconnect(physicsClientId=self._client)
            self._client = -1

    def __enter__(self) -> ClimbSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 -- interpreter shutdown: pybullet may be gone
            pass
