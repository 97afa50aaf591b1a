"""The three action modes: each passes both environment checkers; a residual of zero is the
expert; every internal action carries the load; the safety filter works in each mode."""

import gymnasium as gym
import numpy as np
import pytest

import climb_env  # noqa: F401 -- registers TwoWallClimb-v0
from climb_env import InvalidValueError, SafetyFilter, TwoWallClimbEnv
from planner import StanceMatrices

MODES = ["forces", "residual", "internal"]


@pytest.mark.parametrize("mode", MODES)
def test_both_environment_checkers_pass_in_every_mode(mode):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("TwoWallClimb-v0", scenario="parallel", action_mode=mode)
    assert env.action_space.shape == ((12,) if mode == "internal" else (18,))
    check_env(env.unwrapped)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_a_zero_residual_is_the_expert():
    env = TwoWallClimbEnv("parallel", action_mode="residual")
    env.reset(seed=0)
    for _ in range(40):
        np.testing.assert_allclose(env.expert_action(), 0.0, atol=1e-6)
        np.testing.assert_allclose(env.action_to_forces(np.zeros(18)), env.expert_world_forces(), atol=1e-9)
        env.step(np.zeros(18, np.float32))
    env.close()


def test_every_internal_action_carries_the_load_and_the_expert_is_one():
    env = TwoWallClimbEnv("parallel", action_mode="internal")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(60):
        # near the expert's squeeze, so that the force box does not bind
        action = env.forces_to_action(env.expert_world_forces(), clip=False) + rng.uniform(-0.05, 0.05, 12)
        matrices = StanceMatrices.of(env.hexapod, env.measured_stance())
        local = np.einsum("lij,lj->li", matrices.frames, env.action_to_forces(action)[matrices.legs])
        np.testing.assert_allclose(matrices.equilibrium @ local.ravel(), -matrices.load, atol=1e-6)
        expert = env.expert_world_forces()
        back = env.action_to_forces(env.forces_to_action(expert, clip=False))
        np.testing.assert_allclose(back[matrices.legs], expert[matrices.legs], atol=1e-4)
        env.step(env.expert_action())
    env.close()


@pytest.mark.parametrize("mode", ["residual", "internal"])
def test_the_filter_keeps_random_proposals_safe_in_every_mode(mode):
    env = SafetyFilter(TwoWallClimbEnv("parallel", action_mode=mode), s_mu=1.8)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(120):
        _, _, terminated, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        assert info["filter_feasible"], info["filter_reason"]
        assert info["filter_s_mu"] >= 1.8 - 1e-3
        assert not terminated, info.get("termination_reason")
    assert info["filter_interventions"] > 0
    env.close()


def test_an_unknown_mode_names_the_choices():
    with pytest.raises(InvalidValueError, match="'forces', 'residual', 'internal'"):
        TwoWallClimbEnv("parallel", action_mode="torques")
