import numpy as np

from agents import BCConfig, DAggerConfig, ModelAgent, make_env, record, train_bc, train_dagger


def test_the_expert_relabels_the_states_the_learner_visits(short_env, short):
    """With the learner acting (beta = 0), every label is the planner's action at the visited state."""
    demos = record(short_env, episodes=1, seed=1000)
    learner, _ = train_bc(short_env, demos, BCConfig(epochs=3))
    agent = ModelAgent(learner)
    config = short.replace(max_episode_steps=60)
    env = make_env(config)
    try:
        data = record(env, episodes=1, seed=7, actor=agent.predict, beta=0.0)
    finally:
        env.close()
    env = make_env(config)  # replay in a fresh world: the same states, so the same labels
    try:
        obs, _ = env.reset(seed=7)
        for i in range(len(data)):
            np.testing.assert_allclose(obs, data.observations[i], atol=1e-5)
            np.testing.assert_allclose(env.unwrapped.expert_action(), data.actions[i], atol=1e-5)
            obs, *_ = env.step(agent.predict(obs))
    finally:
        env.close()


def test_dagger_aggregates_the_learner_rollouts(short_env):
    demos = record(short_env, episodes=1, seed=1000)
    config = DAggerConfig(iterations=2, episodes_per_iteration=1, beta=0.5, bc=BCConfig(epochs=3))
    model, data = train_dagger(short_env, demos, config, seed=0)
    assert len(data) > len(demos)
    assert data.n_episodes == demos.n_episodes + 2
    np.testing.assert_array_equal(data.observations[:len(demos)], demos.observations)
    assert model.policy.observation_space.shape == short_env.observation_space.shape
