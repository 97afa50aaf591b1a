"""Facts about the simulated robot: braced it holds, unbraced it falls, forces add up, runs repeat."""


import numpy as np
import pybullet as pb
import pytest

from climb_env.sim import TOE_FRICTION, ClimbSim, quaternion_from_matrix, wall_friction, wall_offsets
from planner import LEFT_LEGS, RIGHT_LEGS, ForcePlanner, Hexapod, Stance, rotation_matrix, scenarios

NORMAL_FORCE = 50.0
"""Preload of each toe against its wall in the hand-made equilibrium [N]."""


def braced_start(terrain, hexapod: Hexapod, normal_force: float = NORMAL_FORCE):
    """A stance on the walls and the servo targets realising a hand-made equilibrium.

    Each toe sits on the projection of its workspace centre onto its wall's contact region (the
    simulated wall is a toe radius further out, so the sphere touches it) and is given
    ``normal_force`` into the robot plus ``m g / 6`` up; the targets are ``q - k^-1 J^T f`` (the
    stiffness model). Returns (toes, q, targets, forces).
    """
    params = hexapod.params
    com = terrain.start_com
    toes, q, forces = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 3))
    for leg in range(6):
        region = terrain.regions_on("left" if leg in LEFT_LEGS else "right")[0]
        normal, offset = region.plane()
        centre = com + params.workspace_centers()[leg]
        toes[leg] = centre - (normal @ centre - offset) * normal
        q[leg] = hexapod.inverse_kinematics(leg, toes[leg] - com)
        forces[leg] = normal_force * normal + [0.0, 0.0, params.weight / 6]
    jacobians = hexapod.jacobians(q)
    targets = q - np.einsum("lji,lj->li", jacobians, forces) / np.asarray(params.joint_stiffness)
    return toes, q, targets, forces


@pytest.fixture(scope="module")
def hexapod():
    return Hexapod()


@pytest.fixture(scope="module")
def parallel():
    return scenarios.parallel()


@pytest.fixture(scope="module")
def held(parallel, hexapod):
    """The robot braced between the parallel walls, after 2 s of simulated time."""
    toes, q, targets, forces = braced_start(parallel, hexapod)
    with ClimbSim(parallel, hexapod.params) as sim:
        sim.reset(parallel.start_com, np.eye(3), q, targets)
        after_reset = sim.toe_positions()
        start = sim.body_state().position
        peak = np.zeros((6, 3))
        for _ in range(int(round(2.0 / sim.control_dt))):
            sim.step()
            peak = np.maximum(peak, sim.peak_torques)
        yield {"sim": sim, "toes": toes, "forces": forces, "after_reset": after_reset, "start": start,
               "peak": peak, "contacts": sim.toe_contacts(), "body": sim.body_state()}


def test_reset_puts_the_toes_where_asked(held):
    np.testing.assert_allclose(held["after_reset"], held["toes"], atol=5e-4)


def test_braced_robot_holds_still_for_two_seconds(held, parallel, hexapod):
    body = held["body"]
    assert held["sim"].time == pytest.approx(2.0)
    assert parallel.start_com[2] - body.position[2] < 0.02
    assert np.linalg.norm(body.position - parallel.start_com) < 0.02
    assert np.linalg.norm(body.linear_velocity) < 1e-3
    slip = np.linalg.norm(held["sim"].toe_positions() - held["after_reset"], axis=1)
    assert slip.max() < 3e-3
    assert held["peak"].max() < hexapod.params.tau_max  # never at the limit, so never clipped


def test_contact_normals_push_the_robot_off_each_wall(held):
    contacts = held["contacts"]
    assert contacts.in_contact.all()
    assert contacts.other_links == 0  # only the toes touch the walls
    assert np.all(contacts.normal[list(LEFT_LEGS), 0] > 0.5 * NORMAL_FORCE)
    assert np.all(contacts.normal[list(RIGHT_LEGS), 0] < -0.5 * NORMAL_FORCE)
    # Normal forces along x only, friction in the wall's plane.
    np.testing.assert_allclose(contacts.normal[:, 1:], 0.0, atol=1e-6)
    np.testing.assert_allclose(contacts.friction[:, 0], 0.0, atol=1e-6)


def test_contact_forces_carry_the_weight(held, hexapod):
    """With the robot at rest, the walls' forces on the toes add up to +m g (docs/ARCHITECTURE.md, Frames)."""
    total = held["contacts"].forces.sum(axis=0)
    weight = hexapod.params.weight
    assert total[2] == pytest.approx(weight, rel=0.03)
    np.testing.assert_allclose(total[:2], 0.0, atol=0.03 * weight)
    assert np.all(held["contacts"].friction[:, 2] > 0)  # friction holds every toe up


def test_stiffness_model_targets_realise_the_commanded_forces(held):
    """Servo targets q - k^-1 J^T f make the walls push with f, toe by toe."""
    measured = held["contacts"].forces
    np.testing.assert_allclose(measured, held["forces"], atol=0.1 * NORMAL_FORCE)


def test_force_planner_targets_hold_and_realise_the_planned_forces(parallel, hexapod):
    """The force planner's joint targets, executed by the PD servos, give its forces back."""
    toes, q, _, _ = braced_start(parallel, hexapod)
    normals = np.array([parallel.regions_on("left" if leg in LEFT_LEGS else "right")[0].normal
                        for leg in range(6)])
    plan = ForcePlanner(hexapod).solve(Stance(toes, normals, q, mu=1.0, com=parallel.start_com))
    assert plan.found, plan.reason
    with ClimbSim(parallel, hexapod.params) as sim:
        sim.reset(parallel.start_com, np.eye(3), q, plan.joint_targets)
        start = sim.toe_positions()
        for _ in range(int(round(1.0 / sim.control_dt))):
            sim.step()
        measured = sim.toe_contacts().forces
        slip = np.linalg.norm(sim.toe_positions() - start, axis=1)
        drop = parallel.start_com[2] - sim.body_state().position[2]
    assert drop < 0.02 and slip.max() < 3e-3
    np.testing.assert_allclose(measured, plan.forces, atol=0.05 * hexapod.params.weight)


def test_contact_points_are_a_toe_radius_from_the_toe_centres(held, hexapod):
    contacts = held["contacts"]
    distance = np.linalg.norm(contacts.points - held["sim"].toe_positions(), axis=1)
    np.testing.assert_allclose(distance, hexapod.params.toe_radius, atol=1e-3)


def test_toes_pulled_off_the_walls_fall(parallel, hexapod):
    """Servo targets that pull every toe 2 cm off its wall leave nothing to hold the robot: it drops.
    (Zero preload is not enough: the body sags a few cm and the sag itself presses the toes on.)"""
    _, q, _, _ = braced_start(parallel, hexapod)
    toes = np.array([hexapod.forward_kinematics(leg, q[leg]) for leg in range(6)])  # body frame
    inward = -0.02 * np.sign(toes[:, :1]) * np.array([1.0, 0.0, 0.0])  # 2 cm toward the gap's middle
    off = np.array([hexapod.inverse_kinematics(leg, toes[leg] + inward[leg]) for leg in range(6)])
    with ClimbSim(parallel, hexapod.params) as sim:
        sim.reset(parallel.start_com, np.eye(3), q, off)
        for _ in range(int(round(1.0 / sim.control_dt))):
            sim.step()
        drop = parallel.start_com[2] - sim.body_state().position[2]
    assert drop > 0.3  # free fall covers 4.9 m in 1 s; anything holding it would stop it


def test_friction_below_the_needed_ratio_slips(hexapod):
    """The hand-made equilibrium needs |f_t| / f_n = (m g / 6) / 50 N ≈ 0.34 at each toe."""
    terrain = scenarios.parallel(mu=0.2)
    _, q, targets, _ = braced_start(terrain, hexapod)
    with ClimbSim(terrain, hexapod.params) as sim:
        sim.reset(terrain.start_com, np.eye(3), q, targets)
        for _ in range(int(round(0.5 / sim.control_dt))):
            sim.step()
        drop = terrain.start_com[2] - sim.body_state().position[2]
    assert drop > 0.05


def test_friction_coefficients_multiply_to_the_region_mu(hexapod):
    terrain = scenarios.parallel(mu=0.6)
    assert wall_friction(terrain) == [0.6, 0.6]
    with ClimbSim(terrain, hexapod.params) as sim:
        toe = pb.getDynamicsInfo(sim.robot_id, sim.toe_link_ids[0], physicsClientId=sim.client_id)
        for wall in sim.wall_ids:
            info = pb.getDynamicsInfo(wall, -1, physicsClientId=sim.client_id)
            assert info[1] * toe[1] == pytest.approx(0.6)
            assert info[6] <= 0.005 and toe[6] <= 0.005  # rolling friction
        sim.set_wall_friction(0.9)
        info = pb.getDynamicsInfo(sim.wall_ids[0], -1, physicsClientId=sim.client_id)
        assert info[1] * TOE_FRICTION == pytest.approx(0.9)


def test_total_mass_and_servo_gains_follow_the_dataclass(parallel, hexapod):
    with ClimbSim(parallel, hexapod.params) as sim:
        assert sim.total_mass() == pytest.approx(hexapod.params.mass)
        kp, kd = sim.gains
        np.testing.assert_allclose(kp, np.tile(hexapod.params.joint_stiffness, (6, 1)))
        np.testing.assert_allclose(kd, hexapod.params.joint_damping)
        sim.set_body_mass(hexapod.params.body_mass + 1.0)
        assert sim.total_mass() == pytest.approx(hexapod.params.mass + 1.0)


def _trajectory(parallel, hexapod, steps: int = 60) -> np.ndarray:
    _, q, targets, _ = braced_start(parallel, hexapod)
    wiggle = np.zeros((6, 3))
    wiggle[1] = [0.0, 0.15, 0.0]  # lift LM's femur a little: the robot shifts on five toes
    rows = []
    with ClimbSim(parallel, hexapod.params) as sim:
        sim.reset(parallel.start_com, np.eye(3), q, targets)
        for k in range(steps):
            sim.set_joint_targets(targets + np.sin(k / 10) * wiggle)
            sim.step()
            body = sim.body_state()
            angles, _ = sim.joint_states()
            rows.append(np.concatenate([body.position, body.orientation, angles.ravel(),
                                        sim.toe_contacts().forces.ravel()]))
    return np.array(rows)


def test_same_inputs_give_the_same_trajectory(parallel, hexapod):
    first, second = _trajectory(parallel, hexapod), _trajectory(parallel, hexapod)
    np.testing.assert_array_equal(first, second)


def test_create_close_cycles_leave_no_client_or_memory_behind(parallel, hexapod, check_create_close_cycles):
    def cycle() -> int:
        sim = ClimbSim(parallel, hexapod.params)
        client = sim.client_id
        sim.step()
        sim.close()
        return client

    check_create_close_cycles(cycle, max_growth=20e6)


def test_close_twice_and_context_manager(parallel, hexapod):
    with ClimbSim(parallel, hexapod.params) as sim:
        client = sim.client_id
        assert pb.isConnected(client)
    assert not pb.isConnected(client)
    sim.close()
    assert sim.client_id == -1


def test_render_gives_an_rgb_image(parallel, hexapod):
    _, q, targets, _ = braced_start(parallel, hexapod)
    with ClimbSim(parallel, hexapod.params) as sim:
        sim.reset(parallel.start_com, np.eye(3), q, targets)
        image = sim.render(160, 120)
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 5  # not a blank frame


def test_set_terrain_rebuilds_the_walls(hexapod):
    with ClimbSim(scenarios.parallel(), hexapod.params) as sim:
        wide = scenarios.parallel(gap=1.5)
        sim.set_terrain(wide)
        assert len(sim.wall_ids) == len(wide.boxes)
        lows = [pb.getAABB(w, physicsClientId=sim.client_id)[0][0] for w in sim.wall_ids]
        highs = [pb.getAABB(w, physicsClientId=sim.client_id)[1][0] for w in sim.wall_ids]
        # The faces sit a toe radius behind the contact regions (x = +-0.75).
        radius = hexapod.params.toe_radius
        assert min(highs) == pytest.approx(-0.75 - radius, abs=1e-3)
        assert max(lows) == pytest.approx(0.75 + radius, abs=1e-3)
        sim.set_terrain(wide, widen=0.01)
        highs = [pb.getAABB(w, physicsClientId=sim.client_id)[1][0] for w in sim.wall_ids]
        assert min(highs) == pytest.approx(-0.76 - radius, abs=1e-3)


@pytest.mark.parametrize("bad", [np.full((6, 3), np.nan), np.zeros((6, 2)), np.zeros(18)])
def test_bad_joint_targets_are_refused(parallel, hexapod, bad):
    with ClimbSim(parallel, hexapod.params) as sim:
        with pytest.raises(ValueError, match="joint_targets"):
            sim.set_joint_targets(bad)
        with pytest.raises(ValueError, match="joint_angles"):
            sim.reset(parallel.start_com, np.eye(3), bad)


def test_bad_pose_is_refused(parallel, hexapod):
    _, q, _, _ = braced_start(parallel, hexapod)
    with ClimbSim(parallel, hexapod.params) as sim:
        with pytest.raises(ValueError, match="rotation"):
            sim.reset(parallel.start_com, 2 * np.eye(3), q)
        with pytest.raises(ValueError, match="body_position"):
            sim.reset([0.0, np.nan, 0.5], np.eye(3), q)


@pytest.mark.parametrize("name", ["parallel", "steps", "obstacle", "angled"])
def test_every_scenario_builds_one_wall_per_box_with_its_regions_friction(name, hexapod):
    """Each box is built with its regions' friction, a toe radius behind the regions on it."""
    terrain = scenarios.by_name(name).with_mu(0.7)
    with ClimbSim(terrain, hexapod.params) as sim:
        assert len(sim.wall_ids) == len(terrain.boxes)
        toe = pb.getDynamicsInfo(sim.robot_id, sim.toe_link_ids[0], physicsClientId=sim.client_id)[1]
        offsets = wall_offsets(terrain, hexapod.params.toe_radius)
        for wall, box, offset in zip(sim.wall_ids, terrain.boxes, offsets, strict=True):
            assert pb.getDynamicsInfo(wall, -1, physicsClientId=sim.client_id)[1] * toe == pytest.approx(0.7)
            position, orientation = pb.getBasePositionAndOrientation(wall, physicsClientId=sim.client_id)
            np.testing.assert_allclose(position, box.center + offset, atol=1e-9)
            rotation = np.array(pb.getMatrixFromQuaternion(orientation)).reshape(3, 3)
            np.testing.assert_allclose(rotation, box.rotation(), atol=1e-9)


def test_body_orientation_round_trips_through_pybullet(rng):
    for rpy in rng.uniform(-np.pi, np.pi, size=(50, 3)) * [1.0, 0.5, 1.0]:
        rotation = rotation_matrix(rpy)
        back = np.array(pb.getMatrixFromQuaternion(quaternion_from_matrix(rotation))).reshape(3, 3)
        np.testing.assert_allclose(back, rotation, atol=1e-12)


def test_rotor_inertia_keeps_a_stretched_swinging_leg_stable():
    """A stretched, unloaded leg bent quickly (a swing's retract) needs a few N m; without the
    servos' rotor inertia its light femur-tibia mode makes the explicit PD loop ring up, torques
    alternating in sign from substep to substep, to most of the limit."""
    from dataclasses import replace

    from planner import HexapodParams

    far = scenarios.parallel(gap=3.0)            # walls out of reach: the legs swing freely
    q = np.tile([0.0, 0.23, -0.735], (6, 1))     # stretched sideways, as toward a wide gap
    bend = np.array([0.0, 0.23, -0.35])          # then bend the knee over 10 control steps
    peaks = {}
    for rotor in (0.0, HexapodParams().rotor_inertia):
        params = replace(HexapodParams(), rotor_inertia=rotor)
        with ClimbSim(far, params) as sim:
            sim.reset(far.start_com, np.eye(3), q)
            peak = 0.0
            for k in range(10):
                sim.set_joint_targets(q + (k + 1) / 10 * bend)
                sim.step()
                peak = max(peak, float(sim.peak_torques[:, 1:].max()))
        peaks[rotor] = peak
    tau_max = HexapodParams().tau_max
    assert peaks[HexapodParams().rotor_inertia] < 0.25 * tau_max
    assert peaks[0.0] > 0.5 * tau_max


@pytest.mark.parametrize("anchor", [False, True], ids=["default", "friction anchor"])
def test_a_toe_touches_its_wall_at_one_point_without_the_friction_anchor(anchor):
    """The paper's contact is a point. Without PyBullet's friction anchor (the default) each toe
    sphere touches its wall at one contact point all through a climb's first swings; with it, the
    contact manifold keeps old points beside the new one (up to four per toe: a small patch, and
    most of the physics' cost)."""
    from collections import Counter

    from climb_env import TwoWallClimbEnv

    env = TwoWallClimbEnv("steps", friction_anchor=anchor)
    try:
        env.reset(seed=0)
        most = 0
        for _ in range(360):   # the first round's swings
            env.step(env.expert_action())
            links = Counter(point[3] for point in pb.getContactPoints(bodyA=env.sim.robot_id,
                                                                      physicsClientId=env.sim.client_id))
            most = max(most, max(links.values(), default=0))
    finally:
        env.close()
    assert most > 1 if anchor else most == 1
