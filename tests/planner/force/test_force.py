import json

import numpy as np
import pytest

from planner import (
    ForcePlanner,
    ForceSettings,
    Hexapod,
    InvalidInputError,
    Stance,
    Status,
    nominal_stance,
    rotation_matrix,
    safety_factors,
)
from planner.force.reference import force_plan_reference

S_MU = 1.8


def perturbed_stance(hexapod, rng, lifted=None, mu=1.0):
    """A random feasible-looking stance: the nominal one with the body moved and tilted a little."""
    base = nominal_stance(hexapod, mu=mu)
    com = base.com + rng.uniform(-0.03, 0.03, 3)
    rotation = rotation_matrix(rng.uniform(-0.08, 0.08, 3))
    toes = base.toes + rng.uniform(-0.04, 0.04, (6, 3)) * [0, 1, 1]
    mask = np.ones(6, dtype=bool)
    if lifted is not None:
        mask[lifted] = False
    return Stance.from_pose(hexapod, toes, base.normals, com, rotation, in_stance=mask, mu=mu)


def check_physics(hexapod, stance, result, s_mu=S_MU):
    weight = hexapod.params.weight
    forces = result.forces
    p = stance.toes_from_com()
    np.testing.assert_allclose(forces.sum(axis=0), [0, 0, weight], rtol=1e-6, atol=1e-6 * weight)
    np.testing.assert_allclose(np.cross(p, forces).sum(axis=0), 0, atol=1e-6 * weight)
    assert np.all(forces[~stance.in_stance] == 0)
    legs = stance.legs
    normal = np.einsum("ij,ij->i", forces[legs], stance.normals[legs])
    tangential = np.linalg.norm(forces[legs] - normal[:, None] * stance.normals[legs], axis=1)
    assert np.all(normal >= -1e-6)
    assert np.all(tangential <= stance.mu[legs] / s_mu * normal * (1 + 1e-6) + 1e-6)
    jac = hexapod.jacobians(stance.joint_angles, stance.rotation_body_to_world)
    torques = np.einsum("nji,nj->ni", jac, forces)
    assert np.all(np.abs(torques) <= hexapod.params.tau_max / 1.0 * (1 + 1e-6))
    np.testing.assert_allclose(result.torques, torques, atol=1e-9)
    factors = safety_factors(hexapod, stance, forces)
    assert factors.s_mu >= s_mu * (1 - 1e-6) and factors.s_tau >= 1 - 1e-6
    assert result.s_mu == pytest.approx(factors.s_mu) and result.s_tau == pytest.approx(factors.s_tau)


def test_nominal_stance_forces_balance_gravity_and_push_into_both_walls():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    result = ForcePlanner(hexapod).solve(stance)
    assert result.found, result.reason
    check_physics(hexapod, stance, result)
    assert np.all(result.forces[:3, 0] > 0), "left-wall toes are pushed toward +x"
    assert np.all(result.forces[3:, 0] < 0), "right-wall toes are pushed toward -x"
    assert result.forces.shape == (6, 3)


@pytest.mark.parametrize("lifted", [None, 0, 1, 2, 3, 4, 5])
def test_random_stances_meet_every_constraint(rng, lifted):
    hexapod = Hexapod()
    planner = ForcePlanner(hexapod)
    for _ in range(5):
        stance = perturbed_stance(hexapod, rng, lifted)
        result = planner.solve(stance)
        assert result.found, result.reason
        check_physics(hexapod, stance, result)


def test_fast_path_agrees_with_cvxpy_reference(rng):
    hexapod = Hexapod()
    for normal_weight in (0.05, 0.3):
        planner = ForcePlanner(hexapod, ForceSettings(normal_weight=normal_weight))
        for lifted in (None, 1, 3):
            stance = perturbed_stance(hexapod, rng, lifted)
            fast = planner.solve(stance)
            reference = force_plan_reference(hexapod, stance, planner.settings)
            assert reference.status == "optimal"
            assert fast.objective == pytest.approx(reference.objective, rel=1e-4, abs=1e-6)
            scale = np.abs(reference.forces).max()
            np.testing.assert_allclose(fast.forces, reference.forces, atol=1e-4 * scale)


def test_an_accelerating_stance_gets_forces_that_also_accelerate_the_body():
    """With the centre of mass accelerating at a, the forces sum to m (g z + a), inside the cones."""
    hexapod = Hexapod()
    base = nominal_stance(hexapod)
    acceleration = np.array([0.1, -0.2, 0.6])
    stance = Stance(base.toes, base.normals, base.joint_angles, com=base.com, payload=1.0,
                    acceleration=acceleration)
    result = ForcePlanner(hexapod).solve(stance)
    assert result.found, result.reason
    mass = hexapod.params.mass + 1.0
    np.testing.assert_allclose(result.forces.sum(axis=0), mass * (np.array([0, 0, 9.81]) + acceleration),
                               atol=1e-6 * mass * 9.81)
    assert result.s_mu >= S_MU * (1 - 1e-6)


def test_normal_weight_trades_torque_for_friction_margin():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    soft = ForcePlanner(hexapod, ForceSettings(normal_weight=0.02)).solve(stance)
    hard = ForcePlanner(hexapod, ForceSettings(normal_weight=1.0)).solve(stance)
    assert hard.forces_local[:, 0].sum() > soft.forces_local[:, 0].sum()
    assert hard.s_tau < soft.s_tau
    capped = ForcePlanner(hexapod, ForceSettings(normal_weight=1.0, min_s_tau=2.0)).solve(stance)
    assert capped.s_tau >= 2.0 * (1 - 1e-6)


@pytest.mark.parametrize("lifted", [None, 2])
def test_force_bounds_hold_and_keep_every_other_constraint(rng, lifted):
    hexapod = Hexapod()
    free = ForcePlanner(hexapod, ForceSettings(normal_weight=1.0))
    for _ in range(3):
        stance = perturbed_stance(hexapod, rng, lifted)
        unbounded = free.solve(stance)
        assert unbounded.found, unbounded.reason
        top = 0.8 * unbounded.forces_local[:, 0].max()  # below the optimum's largest push: binding
        tangent = 0.9 * np.abs(unbounded.forces_local[:, 1:]).max()
        bounded = ForcePlanner(hexapod, ForceSettings(normal_weight=1.0, max_normal_force=top,
                                                      max_tangent_force=tangent)).solve(stance)
        assert bounded.found, bounded.reason
        check_physics(hexapod, stance, bounded)
        assert bounded.forces_local[:, 0].max() <= top * (1 + 1e-6)
        assert np.abs(bounded.forces_local[:, 1:]).max() <= tangent * (1 + 1e-6)
        assert bounded.forces_local[:, 0].max() == pytest.approx(top, rel=1e-4)


def test_force_bounds_that_cannot_carry_the_weight_are_an_infeasible_result():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    # Six toes inside mu/S_mu cones with f_n <= 5 N carry at most 6 * 5 / 1.8 N < m g.
    result = ForcePlanner(hexapod, ForceSettings(max_normal_force=5.0)).solve(stance)
    assert not result.found
    assert "force bounds" in result.reason


@pytest.mark.parametrize("lifted", [None, 2])
def test_a_preferred_band_keeps_every_stance_toe_within_it_where_that_is_safe(rng, lifted):
    hexapod = Hexapod()
    low, high = 30.0, 80.0
    paper = ForcePlanner(hexapod)
    only_band = ForcePlanner(hexapod, ForceSettings(min_normal_force=low, max_normal_force=high))
    banded = ForcePlanner(hexapod, ForceSettings(preferred_normal_force=(low, high)))
    binding = 0
    for _ in range(4):
        stance = perturbed_stance(hexapod, rng, lifted)
        optimum, within = paper.solve(stance), banded.solve(stance)
        assert optimum.found and within.found
        check_physics(hexapod, stance, within)
        if not only_band.solve(stance).found:  # no safe forces in the band: the paper's optimum
            np.testing.assert_allclose(within.forces, optimum.forces, atol=1e-9)
            continue
        normal = within.forces_local[stance.legs, 0]
        assert np.all(normal >= low * (1 - 1e-6)) and np.all(normal <= high * (1 + 1e-6))
        paper_normal = optimum.forces_local[stance.legs, 0]
        binding += int(paper_normal.min() < low or paper_normal.max() > high)
    assert binding > 0, "somewhere the paper's optimum leaves the band and safe forces within it exist"


def test_a_band_that_cannot_carry_the_weight_falls_back_to_the_settings_own_problem(rng):
    hexapod = Hexapod()
    stance = perturbed_stance(hexapod, rng)
    # at most 5 N per toe cannot hold m g inside mu/S_mu cones (test_force_bounds_that_cannot_carry_...)
    banded = ForcePlanner(hexapod, ForceSettings(preferred_normal_force=(0.0, 5.0))).solve(stance)
    paper = ForcePlanner(hexapod).solve(stance)
    assert banded.found and paper.found
    np.testing.assert_allclose(banded.forces, paper.forces, atol=1e-9)
    settings = ForceSettings(min_normal_force=10.0, max_normal_force=100.0,
                             preferred_normal_force=(5.0, 150.0))
    band = settings.preferred()
    assert (band.min_normal_force, band.max_normal_force, band.preferred_normal_force) == (10.0, 100.0, None)
    assert ForceSettings().preferred() is None


def test_low_friction_is_an_infeasible_result_with_a_reason():
    hexapod = Hexapod()
    result = ForcePlanner(hexapod).solve(nominal_stance(hexapod, mu=0.1))
    assert not result.found
    assert result.status == Status.INFEASIBLE and "Infeasible" in result.solver_status
    assert "S_tau" in result.reason or "friction" in result.reason
    assert np.all(result.forces == 0)


def test_planner_is_reused_across_stances_and_masks(rng):
    hexapod = Hexapod()
    planner = ForcePlanner(hexapod)
    first = planner.solve(perturbed_stance(hexapod, rng, 2))
    planner.solve(perturbed_stance(hexapod, rng, None))
    again = planner.solve(perturbed_stance(hexapod, np.random.default_rng(0), 2))
    assert first.found and again.found
    assert planner.n_problems == 2


@pytest.mark.parametrize("change, match", [
    ({"mu": 0.0}, "mu must be positive"), ({"mu": -1.0}, "mu must be positive"),
    ({"toes": np.full((6, 3), np.nan)}, "NaN"), ({"toes": np.zeros((5, 3))}, "shape"),
    ({"in_stance": np.array([1, 1, 0, 0, 0, 0], bool)}, "at least 3"),
    ({"normals": np.zeros((6, 3))}, "zero row")])
def test_bad_stances_raise_errors_that_say_what_to_change(change, match):
    stance = nominal_stance(Hexapod())
    fields = dict(toes=stance.toes, normals=stance.normals, joint_angles=stance.joint_angles,
                  in_stance=stance.in_stance, mu=1.0)
    fields.update(change)
    with pytest.raises(InvalidInputError, match=match):
        Stance(**fields)


def test_bad_planner_settings_raise():
    with pytest.raises(InvalidInputError, match="s_mu"):
        ForceSettings(s_mu=0.5)
    with pytest.raises(InvalidInputError, match="max_normal_force"):
        ForceSettings(max_normal_force=0.0)
    with pytest.raises(InvalidInputError, match="below min_normal_force"):
        ForceSettings(min_normal_force=20.0, max_normal_force=10.0)
    with pytest.raises(InvalidInputError, match="max_tangent_force"):
        ForceSettings(max_tangent_force=float("nan"))
    for band in ((30.0, 20.0), (-1.0, 20.0), (20.0,), (float("nan"), 20.0)):
        with pytest.raises(InvalidInputError, match="preferred_normal_force"):
            ForceSettings(preferred_normal_force=band)
    with pytest.raises(InvalidInputError, match="ForceSettings"):
        ForcePlanner(Hexapod(), {"s_mu": 2.0})
    with pytest.raises(InvalidInputError, match="Stance"):
        ForcePlanner().solve("not a stance")


def test_settings_round_trip_and_reject_unknown_keys():
    settings = ForceSettings(s_mu=2.2, max_normal_force=160.0)
    assert ForceSettings.from_dict(settings.to_dict()) == settings
    banded = ForceSettings(preferred_normal_force=[20, 120])  # a JSON list comes back as a band
    assert banded.preferred_normal_force == (20.0, 120.0)
    assert ForceSettings.from_dict(json.loads(json.dumps(banded.to_dict()))) == banded
    with pytest.raises(InvalidInputError, match="unknown keys"):
        ForceSettings.from_dict({"s_mu": 2.0, "weight": 1.0})


def test_the_reported_size_is_the_problem_built_with_its_force_box():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    plain = ForcePlanner(hexapod).solve(stance)
    boxed = ForcePlanner(hexapod, ForceSettings(max_normal_force=300.0, max_tangent_force=200.0)
                         ).solve(stance)
    assert (plain.n_variables, plain.n_constraints) == (19, 6 + 10 * 6 + 1)
    # one row per normal bound and two per tangent, for each of the six toes
    assert (boxed.n_variables, boxed.n_constraints) == (19, plain.n_constraints + 6 + 4 * 6)
