"""Facts about the gait controller: the schedule covers the plan, the swing toe clears the walls,
forces blend between balanced sets, and zero forces give the IK of the planned toes."""

import numpy as np
import pytest

from climb_env import shipped_plan
from climb_env.gait import PHASES, SWING_PHASES, GaitController, GaitTiming, TurnFilter
from climb_env.sim import wall_offsets
from planner import Hexapod, rotation_matrix


@pytest.fixture(scope="module")
def controller():
    plan = shipped_plan("steps")
    return GaitController(plan, Hexapod(plan.params), 1.0 / 30.0)


@pytest.fixture(scope="module")
def plain_controller(controller):
    """The same schedule without gravity compensation: set-points are then pure kinematics."""
    return GaitController(controller.plan, controller.hexapod, controller.control_dt,
                          gravity_compensation=False)


def test_schedule_visits_every_instant_in_order(controller):
    plan = controller.plan
    instants = [controller.command(s).instant for s in range(controller.n_steps)]
    assert instants[0] == 0 and instants[-1] == plan.n_instants - 1
    assert np.all(np.diff(instants) >= 0) and set(instants) == set(range(plan.n_instants))
    phases = {controller.command(s).phase for s in range(controller.n_steps)}
    assert phases == set(PHASES)
    assert controller.command(controller.n_steps - 1).progress == pytest.approx(1.0)


def test_pushes_end_at_the_planned_body_pose(controller):
    plan = controller.plan
    for k in np.flatnonzero(np.array(plan.instant_kind) == "push")[:6]:
        last = controller.instant_start(k) + controller.segments[
            next(i for i, s in enumerate(controller.segments) if s.instant == k)].steps - 1
        np.testing.assert_allclose(controller.command(last).com, plan.instant_com[k], atol=1e-12)


def test_swing_toe_stays_off_the_walls_and_lands_on_its_foothold(controller):
    """The swinging toe sphere never enters a simulated solid (the terrain's boxes, contact faces a
    toe radius behind the regions), moves at the clearance and lands on the planned foothold."""
    plan, clearance = controller.plan, controller.timing.clearance
    radius = plan.params.toe_radius
    boxes = [(box, box.center + offset) for box, offset in
             zip(plan.terrain.boxes, wall_offsets(plan.terrain, radius))]
    for step in range(controller.n_steps):
        command = controller.command(step)
        if command.phase not in SWING_PHASES:
            continue
        k, leg = command.instant, command.swing_leg
        toe = command.toes[leg]
        for box, centre in boxes:
            local = np.abs(box.rotation().T @ (toe - centre)) - box.half_extents
            outside = np.linalg.norm(np.maximum(local, 0.0)) if np.any(local > 0) else -np.min(-local)
            assert outside >= radius - 1e-9, f"step {step}: toe {leg} inside {box.name!r}"
        if command.phase == "move":
            height = min(plan.normals[k, leg] @ (toe - plan.instant_toes[k, leg]),
                         plan.normals[k + 1, leg] @ (toe - plan.instant_toes[k + 1, leg]))
            assert height >= clearance - 1e-9
        if command.phase == "approach" and command.phase_fraction == 1.0:
            np.testing.assert_allclose(toe, plan.instant_toes[k + 1, leg], atol=1e-12)


def test_the_joint_angles_are_the_ik_of_the_planned_toes(controller):
    hexapod = controller.hexapod
    for step in (0, 40, 400, controller.n_steps - 1):
        command = controller.command(step)
        q = controller.joint_angles(step)
        for leg in range(6):
            toe = hexapod.forward_kinematics(leg, q[leg], command.rotation_body_to_world) + command.com
            np.testing.assert_allclose(toe, command.toes[leg], atol=1e-9)


def test_targets_are_the_stiffness_model_holding_the_legs_weight(controller):
    """q_des = q - k^-1 (J^T f + tau_g): the servo torque at the planned pose, kp (q_des - q),
    balances the wall's force on the toe and the leg's own weight."""
    hexapod, step = controller.hexapod, 400
    command = controller.command(step)
    forces = np.random.default_rng(0).normal(size=(6, 3)) * 20
    q = controller.joint_angles(step)
    torque = np.asarray(hexapod.params.joint_stiffness) * (controller.targets_for(step, forces) - q)
    jacobians = hexapod.jacobians(q, command.rotation_body_to_world)
    gravity = hexapod.gravity_torques(q, command.rotation_body_to_world)
    np.testing.assert_allclose(torque, -np.einsum("lji,lj->li", jacobians, forces) - gravity, atol=1e-9)
    plain = GaitController(controller.plan, hexapod, controller.control_dt, gravity_compensation=False)
    torque = np.asarray(hexapod.params.joint_stiffness) * (plain.targets_for(step, forces) - q)
    np.testing.assert_allclose(torque, -np.einsum("lji,lj->li", jacobians, forces), atol=1e-9)


def test_measured_footholds_move_the_targets_to_where_the_toes_stand(plain_controller, rng):
    """The targets of the legs on the wall reach for the measured footholds: the servos' set-points
    without force and gravity are the IK of those toes at the planned body pose; a lifted toe and
    an unknown (NaN) foothold keep the plan's target."""
    hexapod, plain = plain_controller.hexapod, plain_controller
    step = next(s for s in range(plain.n_steps) if plain.command(s).phase == "move")
    command = plain.command(step)
    footholds = command.toes + rng.uniform(-0.005, 0.005, (6, 3))
    footholds[1] = np.nan
    targets = plain.joint_targets(step, np.zeros((6, 3)), footholds=footholds)
    planned = plain.joint_angles(step)
    for leg in range(6):
        toe = hexapod.forward_kinematics(leg, targets[leg], command.rotation_body_to_world) + command.com
        if leg == command.swing_leg or leg == 1:
            np.testing.assert_allclose(targets[leg], planned[leg], atol=1e-12)
        else:
            np.testing.assert_allclose(toe, footholds[leg], atol=1e-9)


def test_the_planned_acceleration_is_the_second_difference_of_the_planned_path(controller):
    step = next(s for s in range(controller.n_steps) if controller.command(s).phase == "push") + 3
    dt = controller.control_dt
    coms = [controller.command(k).com for k in (step - 1, step, step + 1)]
    second_difference = (coms[2] - 2 * coms[1] + coms[0]) / dt**2
    np.testing.assert_allclose(controller.planned_acceleration(step), second_difference)
    assert np.linalg.norm(controller.planned_acceleration(step)) > 0.01   # a push accelerates
    np.testing.assert_array_equal(controller.planned_acceleration(0), 0.0)
    lift = next(s for s in range(5, controller.n_steps) if controller.command(s).phase == "move")
    np.testing.assert_allclose(controller.planned_acceleration(lift), 0.0, atol=1e-12)   # body still


def test_unload_blends_the_swing_leg_to_zero_and_keeps_the_sum(controller):
    plan = controller.plan
    before = plan.forces[0].copy()
    before[0] = [40.0, 0.0, 20.0]
    before[5] = [-40.0, 0.0, 20.0]
    after = plan.forces[0]
    unload = controller.segments[0]
    controller.reset(before)
    sums = []
    for step in range(unload.start, unload.start + unload.steps):
        controller.joint_targets(step, after)
        sums.append(controller.last_forces.sum(axis=0))
    np.testing.assert_allclose(controller.last_forces, after, atol=1e-12)  # swing leg at zero
    # A blend of two sets is between their sums at every step (balanced sets stay balanced).
    low, high = np.minimum(before.sum(0), after.sum(0)), np.maximum(before.sum(0), after.sum(0))
    assert all(np.all(s >= low - 1e-9) and np.all(s <= high + 1e-9) for s in sums)


def test_bad_timing_is_refused():
    with pytest.raises(ValueError, match="unload"):
        GaitTiming(unload=0.0)


def test_swing_toe_follows_its_path_in_the_world_when_the_body_is_off(plain_controller):
    """With the body 5 mm off its plan, the swing leg's targets put the toe on the planned path in
    the world (to first order); the stance legs keep the plan's body as their reference."""
    controller = plain_controller
    hexapod, error = controller.hexapod, np.array([0.0, -0.005, -0.004])
    step = next(s for s in range(controller.n_steps) if controller.command(s).phase == "move")
    command = controller.command(step)
    controller.reset(np.zeros((6, 3)))
    targets = controller.joint_targets(step, np.zeros((6, 3)), error)
    leg, rotation = command.swing_leg, command.rotation_body_to_world
    toe = hexapod.forward_kinematics(leg, targets[leg], rotation) + command.com + error
    np.testing.assert_allclose(toe, command.toes[leg], atol=2e-4)
    plain = controller.targets_for(step, np.zeros((6, 3)))
    stance = command.in_stance
    np.testing.assert_allclose(targets[stance], plain[stance], atol=1e-12)


def test_swing_toe_follows_its_path_along_the_wall_when_the_body_is_turned(plain_controller):
    """With the body pitched and yawed 1 deg (and 3 mm off) its plan, the swing leg's targets given
    the measured turn put the toe on its planned path along the wall (to first order) and leave the
    turn's shift along the wall's normal to the approach; given the position alone they leave the
    toe where the turned body carries it, ~1 cm off."""
    controller = plain_controller
    hexapod, error = controller.hexapod, np.array([-0.002, 0.0, 0.003])
    step = next(s for s in range(controller.n_steps) if controller.command(s).phase == "approach")
    command = controller.command(step)
    leg, planned = command.swing_leg, command.rotation_body_to_world
    angle = np.radians(1.0)
    measured = rotation_matrix([0.0, angle, angle]) @ planned
    controller.reset(np.zeros((6, 3)))
    turn = TurnFilter(0.0, 1.0 / 30.0).update(measured, planned)  # unfiltered: the measured turn
    targets = controller.joint_targets(step, np.zeros((6, 3)), error, body_turn=turn)
    off = hexapod.forward_kinematics(leg, targets[leg], measured) + command.com + error - command.toes[leg]
    normal = command.normals[leg]
    along_normal = normal @ np.cross(turn, command.toes[leg] - command.com)
    assert abs(along_normal) > 2e-3  # the case carries a shift along the normal
    np.testing.assert_allclose(off - (normal @ off) * normal, 0.0, atol=2e-4)
    assert normal @ off == pytest.approx(along_normal, abs=2e-4)
    controller.reset(np.zeros((6, 3)))
    targets = controller.joint_targets(step, np.zeros((6, 3)), error)
    toe = hexapod.forward_kinematics(leg, targets[leg], measured) + command.com + error
    lever = np.linalg.norm((command.toes[leg] - command.com)[:2])
    assert np.linalg.norm(toe - command.toes[leg]) > 0.5 * angle * lever
