import numpy as np
import pytest
import torch

from agents import BCConfig, ModelAgent, PlannerAgent, evaluate, record, train_bc
from agents.bc import NormalizedExtractor


def test_normalized_extractor_standardises_with_its_statistics():
    import gymnasium as gym

    space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    extractor = NormalizedExtractor(space, mean=[1.0, 2.0, 3.0], std=[2.0, 1.0, 0.5])
    out = extractor(torch.tensor([[3.0, 2.0, 2.0]]))
    np.testing.assert_allclose(out.numpy(), [[1.0, 0.0, -2.0]])
    with pytest.raises(ValueError, match="shape"):
        NormalizedExtractor(space, mean=[0.0, 0.0])


def test_bc_regresses_the_policy_onto_the_expert(short_env):
    """The fitted policy's deterministic action is close to the expert's on the training states."""
    demos = record(short_env, episodes=2, seed=1000, noise=0.01)
    model, losses = train_bc(short_env, demos, BCConfig(epochs=40, seed=0))
    assert losses[-1] < 0.1 * losses[0]
    agent = ModelAgent(model)
    predicted = np.array([agent.predict(o) for o in demos.observations[::10]])
    labels = demos.actions[::10]
    error = np.mean((predicted - labels) ** 2)
    spread = np.mean((labels - labels.mean(axis=0)) ** 2)
    assert error < 0.1 * spread
    # It is a PPO model whose policy keeps the demonstrations' normalisation.
    extractor = model.policy.features_extractor
    np.testing.assert_allclose(extractor.mean.numpy(), demos.observations.mean(axis=0), rtol=1e-4, atol=1e-4)


def test_bc_reaches_a_clear_success_rate_on_a_short_horizon(short):
    """One round of the steps plan (about 300 steps): BC from 8 expert episodes climbs it inside
    the safety filter.

    Measured, not asserted: BC alone falls on this horizon (its small errors jitter the commanded
    forces from step to step and a toe slips; README, "Agents and the safety filter"). Without
    randomisation: the expert's forces depend on mu, payload and servo stiffness, which the
    observation does not show."""
    from agents import make_env

    env = make_env(short)
    try:
        demos = record(env, episodes=8, seed=1000, noise=0.01)
        model, _ = train_bc(env, demos, BCConfig(epochs=60, seed=0))
    finally:
        env.close()
    assert demos.episode_successes.mean() >= 0.75
    planner = evaluate(PlannerAgent(), episodes=3, seed=0, env_config=short).summary
    bc = evaluate(ModelAgent(model, "bc"), episodes=3, seed=0, filter=True, env_config=short).summary
    assert planner.success_rate == 1.0
    assert bc.success_rate >= 0.6, bc
    assert bc.falls == 0
