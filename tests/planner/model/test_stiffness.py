import numpy as np

from planner import ForcePlanner, Hexapod, nominal_stance
from planner.model import (
    joint_targets,
    joint_torques,
    servo_offsets,
    toe_forces,
    wall_deflections,
    whole_body_stiffness,
)


def test_gravity_only_forces_balance_the_load_and_push_outward(rng):
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    stiffness = hexapod.limb_stiffnesses(stance.joint_angles)
    p = stance.toes_from_com()
    # The walls squeeze the legs: each toe is pushed 1 cm back along its inward normal.
    delta_wall = 0.01 * stance.normals
    forces, delta_com = toe_forces(stiffness, p, delta_wall, stance.external_wrench(hexapod))
    weight = hexapod.params.weight
    np.testing.assert_allclose(forces.sum(axis=0), [0, 0, weight], rtol=1e-6, atol=1e-6 * weight)
    np.testing.assert_allclose(np.cross(p, forces).sum(axis=0), 0, atol=1e-6 * weight)
    assert np.all(forces[:3, 0] > 0) and np.all(forces[3:, 0] < 0)
    _, unloaded = toe_forces(stiffness, p, delta_wall, np.zeros(6))
    assert delta_com[2] < unloaded[2]  # the body sags under gravity


def test_whole_body_stiffness_is_symmetric_positive_definite():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    a = whole_body_stiffness(hexapod.limb_stiffnesses(stance.joint_angles), stance.toes_from_com())
    np.testing.assert_allclose(a, a.T, rtol=1e-9, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(a) > 0)


def test_deflection_commands_realise_planned_forces_for_any_gauge(rng):
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    planned = ForcePlanner(hexapod).solve(stance)
    stiffness = hexapod.limb_stiffnesses(stance.joint_angles)
    jac = hexapod.jacobians(stance.joint_angles)
    offsets = servo_offsets(joint_torques(jac, planned.forces), hexapod.params.joint_stiffness)
    p = stance.toes_from_com()
    for delta_com in (np.zeros(6), rng.normal(size=6) * 1e-3):
        # J k^-1 J^T f is K^-1 f (eq. 1): the servo form of the deflection gives the forces back
        delta_wall = wall_deflections(jac, offsets, p, delta_com)
        forces, recovered = toe_forces(stiffness, p, delta_wall, stance.external_wrench(hexapod))
        np.testing.assert_allclose(forces, planned.forces, atol=1e-6)
        np.testing.assert_allclose(recovered, delta_com, atol=1e-9)
    np.testing.assert_allclose(planned.delta_wall, wall_deflections(jac, offsets), atol=1e-12)


def test_joint_targets_make_the_servos_exert_the_planned_torques():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    planned = ForcePlanner(hexapod).solve(stance)
    jac = hexapod.jacobians(stance.joint_angles)
    targets = joint_targets(stance.joint_angles, joint_torques(jac, planned.forces),
                            hexapod.params.joint_stiffness)
    servo = np.asarray(hexapod.params.joint_stiffness) * (targets - stance.joint_angles)
    np.testing.assert_allclose(servo, -planned.torques, atol=1e-9)
    np.testing.assert_allclose(targets, planned.joint_targets, atol=1e-12)
