"""Facts about the environment's settings: each is a keyword of gym.make, stored once, validated
with the planner's error type, and the reward weights act on the reward alone."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from climb_env import EnvSettings, InvalidValueError, Randomization, TwoWallClimbEnv
from planner import InvalidInputError


def test_every_setting_is_a_keyword_of_gym_make():
    env = gym.make("TwoWallClimb-v0", scenario="parallel", slip_penalty=50.0, max_tilt=0.3,
                   normal_force_range=(0, 120))
    settings = env.unwrapped.settings
    assert settings == EnvSettings(slip_penalty=50.0, max_tilt=0.3, normal_force_range=(0.0, 120.0))
    assert env.unwrapped.action_mapping.normal_force_range == (0.0, 120.0)
    env.close()


def test_an_unknown_keyword_names_the_valid_ones():
    with pytest.raises(TypeError, match="slip_penalty"):
        gym.make("TwoWallClimb-v0", scenario="parallel", slip_penatly=50.0)


def test_a_non_positive_mu_is_the_planners_invalid_input():
    with pytest.raises(InvalidInputError) as caught:
        TwoWallClimbEnv("parallel", mu=0.0)
    assert isinstance(caught.value, ValueError)
    assert caught.value.name == "EnvSettings.mu" and caught.value.value == 0.0


@pytest.mark.parametrize("field, value", [
    ("control_hz", 0.0), ("substeps", 2.5), ("solver_iterations", 0), ("normal_force_range", (100.0, 50.0)),
    ("tangent_force_max", -1.0), ("expert_min_normal_force", 500.0), ("expert_max_normal_force", 10.0),
    ("slip_penalty", float("nan")),
    ("torque_soft_limit", 1.5), ("max_tilt", 4.0), ("max_slip", 0.0), ("foothold_margin", -0.01),
    ("swing_turn_phases", ("approach", "landing")), ("swing_turn_phases", "preload"),
    ("expert_fallback", "nearest"), ("servo_gain_estimate_time", 0.0)])
def test_a_setting_outside_its_domain_names_the_field_and_what_it_must_be(field, value):
    with pytest.raises(InvalidValueError, match=f"EnvSettings.{field} must ") as caught:
        EnvSettings(**{field: value})
    assert caught.value.name == f"EnvSettings.{field}"


def test_the_swing_turn_phases_are_stored_as_a_tuple():
    assert EnvSettings(swing_turn_phases=["approach", "preload"]).swing_turn_phases == ("approach", "preload")


def test_a_band_of_no_normal_force_is_refused_when_made_not_when_the_plan_is_solved():
    # (0, 0) would ask the planner for a band no force bound can express (max_normal_force > 0)
    with pytest.raises(InvalidValueError, match="EnvSettings.expert_max_normal_force must be positive"):
        EnvSettings(expert_min_normal_force=0.0, expert_max_normal_force=0.0)


def test_randomize_is_stored_as_a_randomization():
    assert EnvSettings().randomize == Randomization(None, None, None, None)
    assert EnvSettings(randomize=True).randomize == Randomization()
    partial = EnvSettings(randomize={"payload": (0.5, 1)}).randomize
    assert partial == Randomization(None, (0.5, 1.0), None, None)


def test_the_settings_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        EnvSettings().slip_penalty = 1.0


def test_the_slip_penalty_scales_the_slip_term_and_nothing_else():
    """The reward weights do not act on the physics: with the same seed and actions, halving the
    slip penalty halves the slip term exactly and leaves the other terms as they were."""
    records = []
    for penalty in (100.0, 50.0):
        env = gym.make("TwoWallClimb-v0", scenario="parallel", slip_penalty=penalty)
        u = env.unwrapped
        env.reset(seed=0)
        rows = []
        for _ in range(40):
            obs, _, _, _, info = env.step(u.expert_action())
            rows.append([info["reward_slip"], info["reward_progress"], info["reward_torque"],
                         info["reward_effort"], *obs])
        env.close()
        records.append(np.array(rows))
    full, half = records
    assert np.any(full[:, 0] < 0)  # the toes moved: the check has something to scale
    np.testing.assert_array_equal(half[:, 0], full[:, 0] / 2)
    np.testing.assert_array_equal(half[:, 1:], full[:, 1:])


def test_the_contact_solver_runs_the_iterations_asked_for():
    import pybullet as pb

    env = gym.make("TwoWallClimb-v0", scenario="parallel", solver_iterations=10)
    try:
        sim = env.unwrapped.sim
        assert pb.getPhysicsEngineParameters(physicsClientId=sim.client_id)["numSolverIterations"] == 10
    finally:
        env.close()
    default = TwoWallClimbEnv("parallel")
    try:
        parameters = pb.getPhysicsEngineParameters(physicsClientId=default.sim.client_id)
        assert parameters["numSolverIterations"] == 50   # PyBullet's own default
    finally:
        default.close()
