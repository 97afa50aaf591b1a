import numpy as np
import pytest

from agents import Demonstrations, make_env, record


def test_save_load_round_trip(tmp_path, rng):
    demos = Demonstrations(rng.normal(size=(7, 86)), rng.uniform(-1, 1, size=(7, 18)),
                           np.array([1, 0, 0, 1, 0, 0, 0], bool), np.array([True, False]), "steps")
    path = demos.save(tmp_path / "demos")
    assert path.suffix == ".npz"
    loaded = Demonstrations.load(path)
    np.testing.assert_array_equal(loaded.observations, demos.observations)
    np.testing.assert_array_equal(loaded.actions, demos.actions)
    np.testing.assert_array_equal(loaded.episode_starts, demos.episode_starts)
    assert loaded.n_episodes == 2 and loaded.scenario == "steps"
    joined = demos + loaded
    assert len(joined) == 14 and joined.n_episodes == 4


def test_malformed_demonstrations_are_rejected(rng):
    with pytest.raises(ValueError, match="must match"):
        Demonstrations(rng.normal(size=(5, 86)), rng.normal(size=(4, 18)), np.zeros(5, bool))
    with pytest.raises(ValueError, match="NaN"):
        Demonstrations(np.full((2, 86), np.nan), np.zeros((2, 18)), np.zeros(2, bool))


def test_recorded_labels_are_the_experts_action_at_each_state(short):
    """Replaying the episode (same seed and actions, a fresh world) meets the same labels."""
    config = short.replace(max_episode_steps=40)
    env = make_env(config)
    try:
        demos = record(env, episodes=1, seed=5)
    finally:
        env.close()
    assert demos.episode_starts[0] and demos.episode_starts.sum() == 1
    assert np.all(np.abs(demos.actions) <= 1)
    env = make_env(config)
    try:
        obs, _ = env.reset(seed=5)
        for i in range(len(demos)):
            np.testing.assert_allclose(obs, demos.observations[i], atol=1e-6)
            label = env.unwrapped.expert_action()
            np.testing.assert_allclose(label, demos.actions[i], atol=1e-6)
            obs, _, terminated, truncated, _ = env.step(label)
        assert terminated or truncated
    finally:
        env.close()


def test_a_privileged_teacher_labels_with_the_drawn_payload(short):
    """In a randomised environment whose expert knows only the nominal walls, the privileged
    teacher's labels are the expert's actions for the drawn friction and payload (here heavier:
    larger vertical forces), the learner's observations the same states; a knowledge the
    environment has no expert for is rejected (by the environment, at its first label)."""
    config = short.replace(max_episode_steps=5, randomize=True)
    env = make_env(config)
    try:
        taught = record(env, episodes=1, seed=3, knowledge="privileged")
        own = record(env, episodes=1, seed=3)
        assert env.unwrapped.drawn["payload"] > 0.5
        with pytest.raises(ValueError, match="knowledge"):
            record(env, episodes=1, seed=3, knowledge="oracle")
    finally:
        env.close()
    np.testing.assert_array_equal(taught.observations[0], own.observations[0])
    assert not np.allclose(taught.actions[0], own.actions[0])
