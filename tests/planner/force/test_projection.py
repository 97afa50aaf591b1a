import numpy as np
import pytest

from planner import (
    ForcePlanner,
    ForceSettings,
    Hexapod,
    InvalidInputError,
    nominal_stance,
    project_forces,
    safety_factors,
)
from planner.force.reference import projection_reference


def check_safe(hexapod, stance, forces, s_mu, s_tau, min_normal):
    """An independent check of the safe set: equilibrium, shrunk cone, torque limit, f_n >= f_min."""
    weight = hexapod.params.weight
    np.testing.assert_allclose(forces.sum(axis=0), [0, 0, weight], rtol=1e-6, atol=1e-6 * weight)
    np.testing.assert_allclose(np.cross(stance.toes_from_com(), forces).sum(axis=0), 0, atol=1e-6 * weight)
    legs = stance.legs
    normal = np.einsum("ij,ij->i", forces[legs], stance.normals[legs])
    tangential = np.linalg.norm(forces[legs] - normal[:, None] * stance.normals[legs], axis=1)
    assert np.all(normal >= min_normal * (1 - 1e-6))
    assert np.all(tangential <= stance.mu[legs] / s_mu * normal * (1 + 1e-6) + 1e-6)
    factors = safety_factors(hexapod, stance, forces)
    assert factors.s_tau >= s_tau * (1 - 1e-6)


@pytest.mark.parametrize("lifted", [None, 4])
def test_random_proposals_come_out_safe_and_match_the_reference(rng, lifted):
    hexapod = Hexapod()
    mask = np.ones(6, bool)
    if lifted is not None:
        mask[lifted] = False
    stance = nominal_stance(hexapod, in_stance=mask)
    for _ in range(10):
        proposed = rng.normal(scale=60.0, size=(6, 3))
        result = project_forces(stance, proposed, s_mu=1.8, s_tau=1.2, min_normal_force=2.0)
        assert result.feasible, result.reason
        check_safe(hexapod, stance, result.forces, 1.8, 1.2, 2.0)
        reference = projection_reference(hexapod, stance, proposed, 1.8, 1.2, 2.0)
        scale = np.abs(reference.forces).max()
        np.testing.assert_allclose(result.forces, reference.forces, atol=1e-4 * scale)
        assert result.correction == pytest.approx(np.linalg.norm((result.forces - proposed)[stance.legs]))


def test_safe_proposal_passes_unchanged():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    # forces planned for S_mu = 2 lie inside the 1.8 cone with room
    safe = ForcePlanner(hexapod, ForceSettings(s_mu=2.0)).solve(stance).forces
    result = project_forces(stance, safe, s_mu=1.8, min_normal_force=2.0)
    assert result.feasible
    np.testing.assert_allclose(result.forces, safe, atol=1e-9 * hexapod.params.weight)
    assert result.correction < 1e-6


def test_no_safe_forces_returns_the_least_violating_and_says_so():
    hexapod = Hexapod()
    stance = nominal_stance(hexapod, mu=0.05)
    result = project_forces(stance, np.zeros((6, 3)))
    assert not result.feasible
    assert result.violation > 0 and "no forces satisfy" in result.reason
    weight = hexapod.params.weight
    np.testing.assert_allclose(result.forces.sum(axis=0), [0, 0, weight], atol=1e-5 * weight)


def test_bad_proposals_raise():
    stance = nominal_stance(Hexapod())
    with pytest.raises(InvalidInputError, match="shape"):
        project_forces(stance, np.zeros(18))
    with pytest.raises(InvalidInputError, match="NaN"):
        project_forces(stance, np.full((6, 3), np.nan))
    with pytest.raises(InvalidInputError, match="s_tau"):
        project_forces(stance, np.zeros((6, 3)), s_tau=0.5)


def test_force_box_keeps_the_projection_inside_it_and_safe(rng):
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    for _ in range(5):
        proposed = rng.normal(scale=60.0, size=(6, 3)) + 120.0 * stance.normals  # pushes past the box
        result = project_forces(stance, proposed, min_normal_force=2.0, max_normal_force=80.0,
                                max_tangent_force=30.0)
        assert result.feasible, result.reason
        check_safe(hexapod, stance, result.forces, 1.8, 1.0, 2.0)
        local = np.einsum("nij,nj->ni", stance.frames, result.forces)
        assert np.all(local[:, 0] <= 80.0 * (1 + 1e-6))
        assert np.all(np.abs(local[:, 1:]) <= 30.0 * (1 + 1e-6))
        unboxed = project_forces(stance, proposed, min_normal_force=2.0)
        assert unboxed.correction <= result.correction + 1e-6  # the box only removes options


def test_a_box_too_small_to_carry_the_weight_is_infeasible_with_the_reason():
    stance = nominal_stance(Hexapod())
    result = project_forces(stance, np.zeros((6, 3)), max_normal_force=5.0, max_tangent_force=5.0)
    assert not result.feasible and "force box" in result.reason
    with pytest.raises(InvalidInputError, match="max_normal_force"):
        project_forces(stance, np.zeros((6, 3)), min_normal_force=10.0, max_normal_force=5.0)


def test_the_rate_bound_keeps_the_forces_near_the_reference_and_stays_safe(rng):
    """With a reference and max_change, every force component of a stance toe (contact frame) stays
    within max_change of the reference's, inside the safe set; a bound the safe set does not meet
    is dropped and said so."""
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    reference = ForcePlanner(hexapod).solve(stance).forces
    for _ in range(5):
        proposed = reference + rng.normal(scale=60.0, size=(6, 3))
        result = project_forces(stance, proposed, reference=reference, max_change=10.0)
        assert result.feasible and result.rate_bound_met
        check_safe(hexapod, stance, result.forces, 1.8, 1.0, 2.0)
        change = np.einsum("lij,lj->li", stance.frames, result.forces - reference)
        assert np.abs(change).max() <= 10.0 * (1 + 1e-6)
        unbounded = project_forces(stance, proposed)
        assert result.correction >= unbounded.correction - 1e-9   # a subset: never nearer
    far = project_forces(stance, reference, reference=np.zeros((6, 3)), max_change=5.0)
    assert far.feasible and not far.rate_bound_met and "rate bound" in far.reason
    check_safe(hexapod, stance, far.forces, 1.8, 1.0, 2.0)
    with pytest.raises(InvalidInputError, match="max_change"):
        project_forces(stance, reference, reference=reference, max_change=0.0)


def realised_slack(stance, forces, radius, realised_s_mu):
    """Per stance toe, (mu / S) f_n - ||f_t|| - radius sqrt(1 + (mu / S)^2): >= 0 when every force
    within ``radius`` of the toe's keeps the cone shrunk by S (the ball inside that cone)."""
    legs = stance.legs
    normal = np.einsum("ij,ij->i", forces[legs], stance.normals[legs])
    tangential = np.linalg.norm(forces[legs] - normal[:, None] * stance.normals[legs], axis=1)
    slope = stance.mu[legs] / realised_s_mu
    return slope * normal - tangential - radius * np.hypot(1.0, slope)


def test_the_realisation_margin_keeps_every_force_near_the_command_in_the_realised_cone(rng):
    """With realisation_error r and realised_s_mu S, every force within r of each stance toe's
    projected force keeps S_mu >= S (checked on the ball's worst point, by arithmetic and by
    safety_factors); the plain projection of the same proposals does not (so the margin is what
    keeps it); a radius no safe forces allow is dropped and said so."""
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    plain_misses = 0
    for _ in range(10):
        proposed = rng.normal(scale=60.0, size=(6, 3))
        result = project_forces(stance, proposed, realisation_error=6.0, realised_s_mu=1.3)
        assert result.feasible and result.realisation_bound_met, result.reason
        check_safe(hexapod, stance, result.forces, 1.8, 1.0, 2.0)
        assert realised_slack(stance, result.forces, 6.0, 1.3).min() >= -1e-6
        # the ball's worst point: the toe's force moved 6 N straight toward the realised cone's surface
        worst = result.forces.copy()
        for leg in stance.legs:
            n = stance.normals[leg]
            tangent = result.forces[leg] - (result.forces[leg] @ n) * n
            t_hat = tangent / max(np.linalg.norm(tangent), 1e-12)
            slope = stance.mu[leg] / 1.3
            outward = (t_hat - slope * n) / np.hypot(1.0, slope)  # unit normal of the cone's surface
            worst[leg] = result.forces[leg] + 6.0 * outward
        mu_c = safety_factors(hexapod, stance, worst).mu_c_per_leg[stance.legs]
        assert np.min(stance.mu[stance.legs] / mu_c) >= 1.3 * (1 - 1e-6)
        plain = project_forces(stance, proposed)
        plain_misses += realised_slack(stance, plain.forces, 6.0, 1.3).min() < -1e-3
        assert result.correction >= plain.correction - 1e-9  # a subset of the safe set: never nearer
    assert plain_misses > 0
    huge = project_forces(stance, np.zeros((6, 3)), realisation_error=500.0)
    assert huge.feasible and not huge.realisation_bound_met and "realisation margin" in huge.reason
    check_safe(hexapod, stance, huge.forces, 1.8, 1.0, 2.0)
    for bad in (-1.0, np.nan, np.ones(3)):
        with pytest.raises(InvalidInputError, match="realisation_error"):
            project_forces(stance, np.zeros((6, 3)), realisation_error=bad)
    with pytest.raises(InvalidInputError, match="realised_s_mu"):
        project_forces(stance, np.zeros((6, 3)), realisation_error=1.0, realised_s_mu=0.5)
