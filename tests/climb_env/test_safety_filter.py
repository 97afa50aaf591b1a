import importlib.util

import gymnasium as gym
import numpy as np
import pytest

from agents import EnvConfig, RandomAgent, evaluate
from climb_env import SafetyFilter  # importing climb_env registers TwoWallClimb-v0
from planner import ForcePlanner, ForceSettings, PlannerError, safety_factors
from planner.generated import compiler


@pytest.fixture
def env():
    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    yield env
    env.close()


def check_safe(env, forces, s_mu, s_tau, min_normal):
    """Independent arithmetic on the stance toes: equilibrium, shrunk cone, normal force, torques."""
    base = env.unwrapped
    stance = base.measured_stance()
    legs = stance.legs
    load = stance.external_wrench(base.hexapod)
    weight = -load[2]
    f = forces[legs]
    np.testing.assert_allclose(f.sum(axis=0), -load[:3], atol=1e-3 * weight)
    moments = np.cross(stance.toes[legs] - stance.com, f).sum(axis=0)
    np.testing.assert_allclose(moments, -load[3:], atol=1e-3 * weight)
    normal = np.einsum("ij,ij->i", f, stance.normals[legs])
    tangential = np.linalg.norm(f - normal[:, None] * stance.normals[legs], axis=1)
    assert np.all(normal >= min_normal * (1 - 1e-3))
    assert np.all(tangential <= stance.mu[legs] / s_mu * normal * (1 + 1e-3) + 1e-3)
    jac = base.hexapod.jacobians(stance.joint_angles, stance.rotation_body_to_world)
    torques = np.einsum("nji,nj->ni", jac[legs], f)  # tau_i = J_i^T f_i
    assert np.abs(torques).max() <= base.hexapod.params.tau_max / s_tau * (1 + 1e-3)
    assert safety_factors(base.hexapod, stance, forces).s_mu >= s_mu * (1 - 1e-3)


@pytest.mark.parametrize("solver", ["clarabel", pytest.param("generated", marks=pytest.mark.skipif(
    compiler() is None or importlib.util.find_spec("qocogen") is None, reason="no qocogen or C compiler"))])
def test_filtered_random_proposals_are_safe_along_an_expert_episode(env, rng, solver):
    """At stances the expert visits (all six toes down and one lifted), random proposals come out safe,
    with either solver."""
    filt = SafetyFilter(env, s_mu=1.8, s_tau=1.2, min_normal_force=2.0, solver=solver)
    filt.reset(seed=3)
    base = env.unwrapped
    checked, lifted_seen = 0, False
    for step in range(400):
        if step % 25 == 0:
            stance = base.measured_stance()
            lifted_seen |= not stance.in_stance.all()
            proposal = rng.uniform(-1, 1, size=18).astype(np.float32)
            safe = filt.action(proposal)
            report = filt.last_report
            assert report["filter_feasible"], report["filter_reason"]
            assert safe.dtype == np.float32 and filt.action_space.contains(safe)
            forces = base.action_to_forces(safe)
            check_safe(env, forces, 1.8, 1.2, 2.0)
            proposed = base.action_to_forces(proposal)
            assert report["filter_correction"] == pytest.approx(
                np.linalg.norm((forces - proposed)[stance.legs]), rel=1e-3, abs=1e-2)
            lifted = ~stance.in_stance
            np.testing.assert_array_equal(safe.reshape(6, 3)[lifted], proposal.reshape(6, 3)[lifted])
            checked += 1
        _, _, terminated, truncated, _ = filt.step(base.expert_action())
        if terminated or truncated:
            break
    assert checked >= 10
    assert lifted_seen, "the check never met a stance with a lifted leg"
    assert filt.projector.solver == solver


def test_every_stance_toe_is_loaded_where_that_is_safe_else_the_lower_floor_holds(env, rng):
    """Random proposals come out with every stance toe pushing at least the environment's
    expert_min_normal_force (20 N); asked for a floor no safe forces reach (150 N on six toes: the
    torques), the filter keeps the plain floor instead, still safe, and says which floor it kept."""
    base = env.unwrapped
    assert base.settings.expert_min_normal_force == 20.0
    loaded, unreachable = SafetyFilter(env), SafetyFilter(env, loaded_min_normal_force=150.0)
    loaded.reset(seed=0)
    for filt, floor in ((loaded, 20.0), (unreachable, 2.0)):
        safe = filt.action(rng.uniform(-1, 1, size=18).astype(np.float32))
        report = filt.last_report
        assert report["filter_feasible"], report["filter_reason"]
        assert report["filter_min_normal_force"] == floor
        check_safe(env, base.action_to_forces(safe), 1.8, 1.0, floor)
    assert not ForcePlanner(base.hexapod, ForceSettings(min_normal_force=150.0)).solve(
        base.measured_stance()).found  # 150 N is out of reach indeed


def test_safe_proposal_passes_unchanged(env):
    filt = SafetyFilter(env)
    filt.reset(seed=0)
    base = env.unwrapped
    stance = base.measured_stance()
    margin = ForceSettings(s_mu=2.2, min_normal_force=25.0)  # above the filter's loaded floor (20 N)
    safe_forces = ForcePlanner(base.hexapod, margin).solve(stance).forces
    proposal = base.forces_to_action(safe_forces)
    filtered = filt.action(proposal)
    np.testing.assert_allclose(filtered, proposal, atol=1e-4)
    assert filt.last_report["filter_feasible"]
    assert filt.last_report["filter_correction"] < 1e-2  # [N], float32 round trip of the action


def test_no_safe_forces_applies_the_most_margin_and_says_so(env):
    filt = SafetyFilter(env, s_mu=40.0)  # a cone this narrow cannot hold the robot's weight
    filt.reset(seed=0)
    _, _, _, _, info = filt.step(np.zeros(18, dtype=np.float32))
    assert info["filter_feasible"] is False
    assert "no forces satisfy" in info["filter_reason"]
    assert info["filter_correction"] > 0  # it still moved the zero proposal toward the safest forces


def test_a_failing_stance_readout_passes_the_action_through(env, monkeypatch):
    filt = SafetyFilter(env)
    filt.reset(seed=0)

    def broken():
        raise PlannerError("fewer than three toes touch a wall")

    monkeypatch.setattr(env.unwrapped, "measured_stance", broken)
    proposal = np.full(18, 0.3, dtype=np.float32)
    np.testing.assert_array_equal(filt.action(proposal), proposal)
    report = filt.last_report
    assert report["filter_feasible"] is False and "fewer than three toes" in report["filter_reason"]


def test_malformed_actions_are_rejected(env):
    filt = SafetyFilter(env)
    filt.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        filt.step(np.full(18, np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        filt.step(np.zeros(5, dtype=np.float32))
    with pytest.raises(ValueError, match="s_tau"):
        SafetyFilter(env, s_tau=0.5)


def test_random_agent_falls_less_often_with_the_filter():
    """The same random proposals on the same seeded episodes, at the paper's S_mu = 1.8: the filter
    keeps the robot up more often (without it every episode falls)."""
    config = EnvConfig(scenario="steps", s_mu=1.8, max_episode_steps=200)
    bare = evaluate(RandomAgent(seed=1), episodes=3, seed=0, filter=False, env_config=config).summary
    filtered = evaluate(RandomAgent(seed=1), episodes=3, seed=0, filter=True, env_config=config).summary
    assert bare.falls == 3
    assert filtered.falls < bare.falls
    assert filtered.mean_filter_correction > 0


def test_realisation_errors_are_the_measured_minus_the_commanded_force_of_loaded_stance_toes(env):
    base = env.unwrapped
    base.reset(seed=0)
    for _ in range(60):
        base.step(base.expert_action())
    errors, vectors = base.realisation_errors(), base.realisation_error_vectors()
    commanded, measured = base.controller.last_forces, base.measured_contact_forces()
    stance = base.command.in_stance  # the mask the last step commanded with
    loaded = stance & (np.linalg.norm(base.sim.readout().contacts.normal, axis=1) >= base.settings.slip_load)
    assert loaded.sum() >= 3 and np.isnan(errors[~loaded]).all() and np.isnan(vectors[~loaded]).all()
    np.testing.assert_allclose(vectors[loaded], (measured - commanded)[loaded])
    np.testing.assert_allclose(errors[loaded], np.linalg.norm(measured - commanded, axis=1)[loaded])


def test_the_realisation_margin_keeps_the_realised_cone_around_each_command(env, rng):
    """A fixed radius: every applied force within 5 N of the command keeps S_mu >= 1.3 (the ball in
    the cone shrunk by 1.3), besides the filter's own safe set. 'measured': the radius is the largest
    realisation error of the last second (30 steps), 0 after a reset; bad values are refused."""
    base = env.unwrapped
    fixed = SafetyFilter(env, realisation_error=5.0)
    fixed.reset(seed=0)
    safe = fixed.action(rng.uniform(-1, 1, size=18).astype(np.float32))
    report = fixed.last_report
    assert report["filter_feasible"] and report["filter_realisation_bound_met"], report["filter_reason"]
    assert report["filter_realisation_error"] == 5.0
    forces, stance = base.action_to_forces(safe), base.measured_stance()
    check_safe(env, forces, 1.8, 1.0, 20.0)
    legs = stance.legs
    normal = np.einsum("ij,ij->i", forces[legs], stance.normals[legs])
    tangential = np.linalg.norm(forces[legs] - normal[:, None] * stance.normals[legs], axis=1)
    slope = stance.mu[legs] / 1.3
    assert np.all(slope * normal - tangential >= 5.0 * np.hypot(1.0, slope) * (1 - 1e-3))

    measured = SafetyFilter(env, realisation_error="measured")
    measured.reset(seed=0)
    assert measured.realisation_radius == 0.0
    history = []
    for _ in range(45):
        history.append(np.nanmax(base.realisation_errors()))  # what the next action reads
        _, _, terminated, _, info = measured.step(base.expert_action())
        assert not terminated and info["filter_realisation_bound_met"], info["filter_reason"]
        assert info["filter_realisation_error"] == pytest.approx(max(history[-30:]))
    assert 0.0 < measured.realisation_radius < 20.0
    measured.reset(seed=0)
    assert measured.realisation_radius == 0.0
    for bad in ("sometimes", -1.0, np.nan, np.full(6, 2.0)):
        with pytest.raises(ValueError, match="realisation_error"):
            SafetyFilter(env, realisation_error=bad)
    with pytest.raises(ValueError, match="realised_s_mu"):
        SafetyFilter(env, realised_s_mu=0.9)


def test_the_transient_realisation_margin_takes_the_change_of_each_toes_error_from_step_to_step(env):
    """'transient': the radius is the largest change of a loaded toe's realisation error vector
    between two steps (toes loaded in both), over the last second; smaller than the error itself
    when part of it persists; 0 after a reset."""
    base = env.unwrapped
    transient = SafetyFilter(env, realisation_error="transient")
    transient.reset(seed=0)
    changes, errors, previous = [], [], None
    for _ in range(45):
        vectors = base.realisation_error_vectors()  # what the next action reads
        if previous is not None:
            change = np.linalg.norm(vectors - previous, axis=1)
            if np.isfinite(change).any():
                changes.append(np.nanmax(change))
        previous = vectors
        errors.append(np.nanmax(base.realisation_errors()))
        _, _, terminated, _, info = transient.step(base.expert_action())
        assert not terminated and info["filter_realisation_bound_met"], info["filter_reason"]
        assert info["filter_realisation_error"] == pytest.approx(max(changes[-30:], default=0.0))
    assert 0.0 < transient.realisation_radius < max(errors[-30:])
    transient.reset(seed=0)
    assert transient.realisation_radius == 0.0
