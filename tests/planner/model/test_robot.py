import numpy as np
import pytest

from planner import Hexapod, HexapodParams, InvalidInputError, UnreachableError
from planner.model import (
    limb_stiffness,
    linearized_rotation,
    linearized_rotation_rows,
    rotation_matrix,
    rotation_vector,
    rpy_from_rotation,
)


def random_joint_angles(rng, n):
    """Joint angles within the limits whose toe is in front of the coxa axis.

    Behind the axis (a folded leg reaching under the hip) IK's answer is the same toe with the
    coxa turned half a turn, outside its limits: those configurations are not IK's workspace.
    """
    p = HexapodParams()
    samples = []
    while len(samples) < n:
        q = np.array([rng.uniform(-p.coxa_limit, p.coxa_limit), rng.uniform(*p.femur_limits),
                      rng.uniform(*p.tibia_limits)])
        rho = p.coxa_length + p.femur_length * np.cos(q[1]) + p.tibia_length * np.cos(q[1] + q[2])
        if rho > p.coxa_length:
            samples.append(q)
    return np.array(samples)


def test_ik_inverts_fk_over_the_workspace(rng):
    hexapod = Hexapod()
    for leg in range(6):
        for q in random_joint_angles(rng, 200):
            toe = hexapod.forward_kinematics(leg, q)
            np.testing.assert_allclose(hexapod.inverse_kinematics(leg, toe), q, atol=1e-9)


def test_ik_inverts_fk_with_a_rotated_body(rng):
    hexapod = Hexapod()
    rotation = rotation_matrix([0.1, -0.05, 0.2])
    for leg in range(6):
        q = random_joint_angles(rng, 1)[0]
        toe = hexapod.forward_kinematics(leg, q, rotation)
        np.testing.assert_allclose(hexapod.inverse_kinematics(leg, toe, rotation), q, atol=1e-9)


def test_jacobian_matches_finite_differences(rng):
    hexapod = Hexapod()
    eps = 1e-6
    for leg in range(6):
        q = random_joint_angles(rng, 1)[0]
        numeric = np.column_stack([
            (hexapod.forward_kinematics(leg, q + eps * e) - hexapod.forward_kinematics(leg, q - eps * e))
            / (2 * eps) for e in np.eye(3)])
        np.testing.assert_allclose(hexapod.jacobian(leg, q), numeric, atol=1e-8)
        batch = hexapod.jacobians(np.tile(q, (6, 1)))[leg]
        np.testing.assert_allclose(batch, numeric, atol=1e-8)


def test_limb_stiffness_is_symmetric_positive_definite(rng):
    hexapod = Hexapod()
    for leg in range(6):
        q = random_joint_angles(rng, 1)[0]
        stiffness = hexapod.limb_stiffnesses(np.tile(q, (6, 1)))[leg]
        np.testing.assert_allclose(stiffness, stiffness.T, rtol=1e-9, atol=1e-6)
        assert np.all(np.linalg.eigvalsh(stiffness) > 0)
        # A force K dx at the toe needs joint torques k dq with dx = J dq (eq. 1 read backwards).
        jac = hexapod.jacobian(leg, q)
        dq = rng.normal(size=3) * 1e-3
        np.testing.assert_allclose(jac.T @ stiffness @ jac @ dq,
                                   np.asarray(hexapod.params.joint_stiffness) * dq, rtol=1e-6)


def test_a_stretched_leg_has_no_stiffness_and_the_error_names_it():
    hexapod = Hexapod()
    stretched = np.zeros((6, 3))
    stretched[:, 2] = -0.5
    stretched[4] = [0.0, 0.3, 0.0]  # RM straight: femur and tibia in line
    jacobians = hexapod.jacobians(stretched)
    with pytest.raises(InvalidInputError, match="RM.*singular"):
        limb_stiffness(jacobians, hexapod.params.joint_stiffness, legs=range(6))


def test_unreachable_target_says_which_leg_and_why():
    hexapod = Hexapod()
    with pytest.raises(UnreachableError, match="LM.*outside the leg's reach") as caught:
        hexapod.inverse_kinematics(1, [-2.0, 0.0, 0.0])
    assert caught.value.leg == 1
    np.testing.assert_allclose(caught.value.target, [-2.0, 0.0, 0.0])
    assert "outside the leg's reach" in caught.value.reason
    assert not hexapod.is_reachable(1, [-2.0, 0.0, 0.0])


def test_a_target_beyond_a_joint_limit_names_the_joint():
    hexapod = Hexapod()
    p = hexapod.params
    q = np.array([p.coxa_limit + 0.2, 0.3, -1.0])  # reachable, but the coxa beyond its limit
    with pytest.raises(UnreachableError, match="coxa angle") as caught:
        hexapod.inverse_kinematics(0, hexapod.forward_kinematics(0, q))
    assert caught.value.leg == 0


def test_workspace_ball_is_inside_the_reachable_set(rng):
    hexapod = Hexapod()
    p = hexapod.params
    centers = p.workspace_centers()
    for leg in range(6):
        directions = rng.normal(size=(100, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        for point in centers[leg] + p.workspace_radius * rng.uniform(0, 1, (100, 1)) * directions:
            assert hexapod.is_reachable(leg, point)


def test_default_parameters_are_table_one():
    p = HexapodParams()
    table_one = (0.057, 0.195, 0.375, 10.3, 26.0)
    assert (p.coxa_length, p.femur_length, p.tibia_length, p.mass, p.tau_max) == table_one
    assert p.body_mass == pytest.approx(8.5)


@pytest.mark.parametrize("kwargs", [{"mass": -1.0}, {"leg_mass": 2.0}, {"joint_stiffness": (1.0, 0.0, 1.0)},
                                    {"mount_yaw": (0.0, 1.0)}])
def test_bad_parameters_raise(kwargs):
    with pytest.raises(InvalidInputError):
        HexapodParams(**kwargs)


def test_bad_joint_angles_raise():
    hexapod = Hexapod()
    with pytest.raises(InvalidInputError, match="shape"):
        hexapod.forward_kinematics(0, [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="NaN"):
        hexapod.jacobian(0, [0.0, np.nan, 0.0])
    with pytest.raises(InvalidInputError, match="leg must be"):
        hexapod.forward_kinematics(6, [0.0, 0.0, 0.0])


def test_linearised_rotation_is_within_three_percent_below_ten_degrees(rng):
    """Paper, eq. 9: under 3 % (Frobenius, relative) for rotations smaller than 10 degrees."""
    for _ in range(200):
        angles = rng.normal(size=3)
        angles *= np.deg2rad(10) * rng.uniform(0, 1) / np.linalg.norm(angles)
        exact = rotation_matrix(angles)
        error = np.linalg.norm(linearized_rotation(angles) - exact) / np.linalg.norm(exact)
        assert error < 0.03


def test_rotation_vector_inverts_the_exponential_map_as_scipy_does(rng):
    """The rotation vector of exp([v]x) is v for angles below pi (the turn the swinging toe follows),
    and it is scipy's Rotation.as_rotvec, which the environment used before (to rounding here; the
    same bits with scipy 1.17), at small angles, large ones and the half turns."""
    from scipy.spatial.transform import Rotation

    vectors = rng.normal(size=(3000, 3)) * np.repeat([1e-7, 1e-3, 0.05, 0.5, 1.5], 600)[:, None]
    vectors = vectors[np.linalg.norm(vectors, axis=1) < np.pi - 1e-6]
    matrices = list(Rotation.from_rotvec(vectors).as_matrix())
    for vector, matrix in zip(vectors, matrices):
        np.testing.assert_allclose(rotation_vector(matrix), vector, rtol=1e-8, atol=1e-13)
    # products of rotations (what the turn filter takes), the identity and the half turns
    matrices += [a @ b.T for a, b in zip(matrices[::2], matrices[1::2])]
    matrices += [np.eye(3)] + [np.diag(d) for d in ([1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0])]
    for matrix in matrices:
        np.testing.assert_allclose(rotation_vector(matrix), Rotation.from_matrix(matrix).as_rotvec(),
                                   rtol=1e-12, atol=1e-15)


def test_the_micp_rows_of_a_rotated_body_point_are_eq_9(rng):
    """The posture MICP writes R(Theta) v as v + B Theta; that is eq. 9's matrix applied to v."""
    for _ in range(20):
        v, angles = rng.normal(size=3), rng.normal(size=3) * 0.1
        np.testing.assert_allclose(v + linearized_rotation_rows(v) @ angles, linearized_rotation(angles) @ v,
                                   atol=1e-15)


def test_gravity_torques_are_minus_the_gradient_of_the_legs_potential_energy(rng):
    """tau_g = -dV/dq with V the links' potential energy, each link's mass at its middle and the
    toe's at the toe, for a tilted body."""
    hexapod = Hexapod()
    p = hexapod.params
    rotation = rotation_matrix([0.1, -0.2, 0.3])
    masses = p.link_masses()

    def energy(q):
        total = 0.0
        for leg in range(6):
            q1, q2, q3 = q[leg]
            phi = p.mount_yaw[leg] + q1
            direction = np.array([np.cos(phi), np.sin(phi), 0.0])
            for (a, b, c), m in zip(((p.coxa_length / 2, 0, 0), (p.coxa_length, p.femur_length / 2, 0),
                                     (p.coxa_length, p.femur_length, p.tibia_length / 2),
                                     (p.coxa_length, p.femur_length, p.tibia_length)), masses):
                rho = a + b * np.cos(q2) + c * np.cos(q2 + q3)
                h = b * np.sin(q2) + c * np.sin(q2 + q3)
                point = rotation @ (p.hip_positions()[leg] + rho * direction + [0.0, 0.0, h])
                total += m * p.gravity * point[2]
        return total

    q = random_joint_angles(rng, 6)
    eps = 1e-6
    numeric = np.zeros((6, 3))
    for leg in range(6):
        for joint in range(3):
            step = np.zeros((6, 3))
            step[leg, joint] = eps
            numeric[leg, joint] = -(energy(q + step) - energy(q - step)) / (2 * eps)
    np.testing.assert_allclose(hexapod.gravity_torques(q, rotation), numeric, atol=1e-8)
    assert sum(masses) == pytest.approx(p.leg_mass)


def test_rpy_from_rotation_inverts_the_rotation(rng):
    for _ in range(500):
        rpy = rng.uniform(-1.5, 1.5, size=3) * [2.0, 1.0, 2.0]
        np.testing.assert_allclose(rpy_from_rotation(rotation_matrix(rpy)), rpy, atol=1e-9)


def test_ik_of_several_legs_is_each_legs_ik(rng):
    hexapod = Hexapod()
    rotation = rotation_matrix([0.1, -0.05, 0.2])
    q = np.array([random_joint_angles(rng, 1)[0] for _ in range(6)])
    toes = np.array([rotation @ hexapod.forward_kinematics(leg, q[leg]) for leg in range(6)])
    np.testing.assert_allclose(hexapod.inverse_kinematics_legs(toes, rotation), q, atol=1e-9)
    np.testing.assert_allclose(hexapod.inverse_kinematics_legs(toes[[4, 1]], rotation, [4, 1]), q[[4, 1]],
                               atol=1e-9)
    toes[2] *= 5.0   # far out of reach
    with pytest.raises(UnreachableError, match="LB") as caught:
        hexapod.inverse_kinematics_legs(toes, rotation)
    assert caught.value.leg == 2


def _reference_leg_ik(hexapod, leg, toe):
    """The leg's closed-form IK on plain Python floats, as the climbs recorded up to 2026-12-19
    computed it (numpy's scalar arctan2, hypot and arccos, math's sin and cos); None when the toe
    is out of reach or beyond a joint limit."""
    import math
    p = hexapod.params
    hx, hy, hz = p.hip_positions()[leg].tolist()
    dx, dy, height = toe[0] - hx, toe[1] - hy, toe[2] - hz

    def wrap(angle):
        return (float(angle) + math.pi) % (2 * math.pi) - math.pi
    q1 = wrap(np.arctan2(dy, dx) - float(p.mount_yaw[leg]))
    rho = float(np.hypot(dx, dy)) - p.coxa_length
    reach = float(np.hypot(rho, height))
    if reach > p.femur_length + p.tibia_length or reach < abs(p.tibia_length - p.femur_length):
        return None
    cos_knee = (reach**2 - p.femur_length**2 - p.tibia_length**2) / (2 * p.femur_length * p.tibia_length)
    q3 = -float(np.arccos(min(1.0, max(-1.0, cos_knee))))
    q2 = wrap(np.arctan2(height, rho) - np.arctan2(p.tibia_length * math.sin(q3),
                                                   p.femur_length + p.tibia_length * math.cos(q3)))
    limits = [(-p.coxa_limit, p.coxa_limit), p.femur_limits, p.tibia_limits]
    if not all(low - 1e-9 <= a <= high + 1e-9 for a, (low, high) in zip((q1, q2, q3), limits)):
        return None
    return [q1, q2, q3]


def test_ik_gives_the_bits_the_recorded_climbs_were_made_with(rng):
    """The IK of one leg and of several at once gives the very bits of the plain-float closed form
    the climbs of the studies were recorded with (the simulated climbs follow the servo targets bit
    for bit), and refuses exactly the toes that form refuses, naming the first such leg."""
    hexapod = Hexapod()
    centres = hexapod.params.workspace_centers()
    reached = refused = 0
    for _ in range(2000):
        legs = sorted(rng.choice(6, size=int(rng.integers(1, 7)), replace=False).tolist())
        toes = centres[legs] + rng.normal(scale=0.08, size=(len(legs), 3))   # body frame
        reference = [_reference_leg_ik(hexapod, leg, toe.tolist()) for leg, toe in zip(legs, toes)]
        if any(q is None for q in reference):
            first = legs[[q is None for q in reference].index(True)]
            with pytest.raises(UnreachableError) as caught:
                hexapod.inverse_kinematics_legs(toes, None, legs)
            assert caught.value.leg == first
            assert "reach" in caught.value.reason or "limits" in caught.value.reason
            refused += 1
            continue
        expected = np.array(reference)
        assert hexapod.inverse_kinematics_legs(toes, None, legs).tobytes() == expected.tobytes()
        for leg, toe, q in zip(legs, toes, expected):
            assert hexapod.inverse_kinematics(leg, toe).tobytes() == q.tobytes()
        reached += 1
    assert reached > 1000 and refused > 50
