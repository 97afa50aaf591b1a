"""The generated URDF is the planner's robot: same kinematics, masses and joint limits."""

import os
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest

from climb_env.sim import hexapod_urdf, joint_names, link_masses, toe_link_names
from planner import Hexapod, HexapodParams, rotation_matrix


@pytest.fixture
def client():
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(physicsClientId=cid)


def _load(client, params, tmp_path, fixed_base=True, position=(0, 0, 0), orientation=(0, 0, 0, 1)):
    path = os.path.join(tmp_path, "hexapod.urdf")
    with open(path, "w") as f:
        f.write(hexapod_urdf(params))
    robot = pb.loadURDF(path, position, orientation, useFixedBase=fixed_base,
                        flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    infos = [pb.getJointInfo(robot, j, physicsClientId=client)
             for j in range(pb.getNumJoints(robot, physicsClientId=client))]
    joints = {info[1].decode(): info[0] for info in infos}
    links = {info[12].decode(): info[0] for info in infos}
    return robot, [joints[n] for n in joint_names()], [links[n] for n in toe_link_names()], infos


def _random_angles(params: HexapodParams, rng, n: int) -> np.ndarray:
    low = np.array([-params.coxa_limit, params.femur_limits[0], params.tibia_limits[0]])
    high = np.array([params.coxa_limit, params.femur_limits[1], params.tibia_limits[1]])
    return rng.uniform(low, high, size=(n, 6, 3))


@pytest.mark.parametrize("params", [
    HexapodParams(),
    HexapodParams(coxa_length=0.08, femur_length=0.22, tibia_length=0.31, hip_radius=0.17,
                  mount_yaw=tuple(np.deg2rad([100.0, 170.0, 250.0, 80.0, 10.0, -70.0]))),
], ids=["default", "other-geometry"])
def test_toe_links_sit_where_the_planner_puts_the_toes(client, params, rng, tmp_path):
    """For random joint angles and a random body pose, PyBullet's toe frame = R FK(q) + p."""
    hexapod = Hexapod(params)
    position = rng.uniform(-1, 1, 3)
    rpy = rng.uniform(-0.5, 0.5, 3)
    rotation = rotation_matrix(rpy)
    orientation = pb.getQuaternionFromEuler(rpy.tolist())  # PyBullet's Euler is also R = Rz Ry Rx
    robot, joint_ids, toe_ids, _ = _load(client, params, tmp_path, True, position.tolist(), orientation)
    for q in _random_angles(params, rng, 20):
        for joint, angle in zip(joint_ids, q.reshape(-1), strict=True):
            pb.resetJointState(robot, joint, angle, physicsClientId=client)
        states = pb.getLinkStates(robot, toe_ids, computeForwardKinematics=1, physicsClientId=client)
        simulated = np.array([s[4] for s in states])
        planned = np.array([position + hexapod.forward_kinematics(leg, q[leg], rotation) for leg in range(6)])
        np.testing.assert_allclose(simulated, planned, atol=1e-6)


def test_masses_add_up_to_the_dataclass(client, tmp_path):
    params = HexapodParams()
    robot, joint_ids, toe_ids, infos = _load(client, params, tmp_path, fixed_base=False)
    masses = [pb.getDynamicsInfo(robot, j, physicsClientId=client)[0] for j in range(-1, len(infos))]
    assert sum(masses) == pytest.approx(params.mass, rel=1e-9)
    assert masses[0] == pytest.approx(params.body_mass, rel=1e-9)
    leg_links = [j for j in range(len(infos)) if infos[j][12].decode().startswith("LM_")]
    assert sum(masses[1 + j] for j in leg_links) == pytest.approx(params.leg_mass, rel=1e-9)
    assert link_masses(params).total == pytest.approx(params.mass, rel=1e-12)


def test_inertias_are_written_and_physical():
    """Every link has a positive mass and an inertia obeying the triangle inequality."""
    root = ET.fromstring(hexapod_urdf(HexapodParams()))
    links = root.findall("link")
    assert len(links) == 1 + 6 * 4
    for link in links:
        inertia = link.find("inertial/inertia")
        assert inertia is not None, link.get("name")
        ixx, iyy, izz = (float(inertia.get(k)) for k in ("ixx", "iyy", "izz"))
        assert float(link.find("inertial/mass").get("value")) > 0
        assert min(ixx, iyy, izz) > 0
        assert ixx + iyy >= izz and iyy + izz >= ixx and izz + ixx >= iyy, link.get("name")


def test_each_leg_link_carries_its_servo_rotor_about_the_joint_axis():
    params = HexapodParams()
    with_rotor = ET.fromstring(hexapod_urdf(params))
    without = ET.fromstring(hexapod_urdf(replace(params, rotor_inertia=0.0)))
    for link, bare in zip(with_rotor.findall("link"), without.findall("link")):
        name = link.get("name")
        added = [float(link.find("inertial/inertia").get(k)) - float(bare.find("inertial/inertia").get(k))
                 for k in ("ixx", "iyy", "izz")]
        axis, other = params.rotor_inertia, params.rotor_inertia / 2
        if name.endswith(("femur", "tibia")):
            assert added == pytest.approx([other, axis, other])
        elif name.endswith("coxa"):
            assert added == pytest.approx([other, other, axis])
        else:
            assert added == pytest.approx([0.0, 0.0, 0.0]), name


def test_joint_limits_and_effort_come_from_the_dataclass(client, tmp_path):
    params = HexapodParams()
    _, joint_ids, toe_ids, infos = _load(client, params, tmp_path)
    expected = [(-params.coxa_limit, params.coxa_limit), params.femur_limits, params.tibia_limits]
    for k, joint in enumerate(joint_ids):
        info = infos[joint]
        assert info[2] == pb.JOINT_REVOLUTE
        np.testing.assert_allclose(info[8:10], expected[k % 3], atol=1e-9)
        assert info[10] == pytest.approx(params.tau_max)
    for toe in toe_ids:
        assert infos[toe][2] == pb.JOINT_FIXED


def test_toe_is_the_only_part_of_the_leg_end_that_can_touch():
    """The tibia's collision capsule stops before the toe sphere, so wall contacts are per toe."""
    params = HexapodParams()
    root = ET.fromstring(hexapod_urdf(params))
    tibia = next(link for link in root.findall("link") if link.get("name") == "LF_tibia")
    capsule = tibia.find("collision/geometry/capsule")
    centre = float(tibia.find("collision/origin").get("xyz").split()[0])
    end = centre + float(capsule.get("length")) / 2 + float(capsule.get("radius"))
    assert end < params.tibia_length - params.toe_radius


def test_massless_legs_are_refused():
    with pytest.raises(ValueError, match="leg_mass"):
        hexapod_urdf(HexapodParams(leg_mass=0.0))


def test_the_models_gravity_torques_are_the_simulated_legs(client, tmp_path, rng):
    """Hexapod.gravity_torques, which the set-points add, is -dV/dq of the URDF's links (their
    masses and centres of mass as PyBullet has them), for a tilted body."""
    params = HexapodParams()
    orientation = pb.getQuaternionFromEuler([0.15, -0.1, 0.4])
    robot, joints, _, infos = _load(client, params, tmp_path, fixed_base=True, orientation=orientation)
    masses = [pb.getDynamicsInfo(robot, info[0], physicsClientId=client)[0] for info in infos]
    rotation = np.array(pb.getMatrixFromQuaternion(orientation)).reshape(3, 3)

    def energy(q):
        for joint, angle in zip(joints, q.ravel()):
            pb.resetJointState(robot, joint, float(angle), physicsClientId=client)
        heights = [pb.getLinkState(robot, info[0], computeForwardKinematics=1, physicsClientId=client)[0][2]
                   for info in infos]
        return params.gravity * float(np.dot(masses, heights))

    q = _random_angles(params, rng, 1)[0]
    eps = 1e-6
    numeric = np.zeros(18)
    for k in range(18):
        step = np.zeros(18)
        step[k] = eps
        numeric[k] = -(energy(q.ravel() + step) - energy(q.ravel() - step)) / (2 * eps)
    np.testing.assert_allclose(Hexapod(params).gravity_torques(q, rotation), numeric.reshape(6, 3), atol=1e-7)
