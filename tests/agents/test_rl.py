import json

import numpy as np
import pytest
from stable_baselines3 import PPO, SAC

from agents import BCConfig, ModelAgent, RLConfig, record, train_bc, train_rl


def test_ppo_with_the_filter_in_subprocesses_logs_checkpoints_and_counts_falls(tmp_path, short):
    config = RLConfig(algorithm="ppo", env=short.replace(safety_filter=True, max_episode_steps=50),
                      total_timesteps=128, n_envs=2, n_steps=32, batch_size=32, checkpoint_every=64,
                      run_dir=str(tmp_path))
    result = train_rl(config)
    assert isinstance(result.model, PPO) and result.model_path.exists()
    assert result.safety["steps"] >= 128
    assert result.safety["falls"] <= result.safety["episodes"]
    assert any((tmp_path / "checkpoints").glob("ppo_*_steps.zip"))
    assert any((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
    saved = json.loads((tmp_path / "training.json").read_text())
    assert saved["training_safety"]["falls"] == result.safety["falls"]
    assert saved["config"]["env"]["safety_filter"] is True
    # the learning curve's data: every episode once, in order, with the totals' successes and falls
    log = np.array(saved["training_safety"]["episode_log"]).reshape(-1, 3)
    assert len(log) == result.safety["episodes"] and np.all(np.diff(log[:, 0]) >= 0)
    assert log[:, 1].sum() == result.safety["successes"] and log[:, 2].sum() == result.safety["falls"]


def test_sac_trains_and_reloads(tmp_path, short):
    config = RLConfig(algorithm="sac", env=short.replace(safety_filter=True, max_episode_steps=50),
                      total_timesteps=120, batch_size=32, checkpoint_every=0, run_dir=str(tmp_path))
    result = train_rl(config)
    agent = ModelAgent.load(result.model_path)
    assert isinstance(agent.model, SAC)
    obs = np.zeros(result.model.observation_space.shape, np.float32)
    np.testing.assert_allclose(agent.predict(obs), ModelAgent(result.model).predict(obs), atol=1e-6)


def test_ppo_starts_from_behaviour_cloning(tmp_path, short_env, short):
    demos = record(short_env, episodes=1, seed=1000)
    bc, _ = train_bc(short_env, demos, BCConfig(epochs=5))
    path = ModelAgent(bc).save(tmp_path / "bc.zip")
    loaded = PPO.load(path, device="cpu")
    obs = demos.observations[:20]
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0],
                               bc.predict(obs, deterministic=True)[0], atol=1e-6)
    config = RLConfig(algorithm="ppo", env=short.replace(max_episode_steps=40), total_timesteps=64,
                      n_steps=32, batch_size=32, checkpoint_every=0, init_from=str(path),
                      run_dir=str(tmp_path / "ppo"))
    result = train_rl(config)
    # The network BC trained is the one PPO fine-tunes: same architecture and normalisation.
    assert result.model.policy.features_extractor.mean.shape == bc.policy.features_extractor.mean.shape
    np.testing.assert_allclose(result.model.policy.features_extractor.mean.numpy(),
                               bc.policy.features_extractor.mean.numpy())


def test_only_ppo_starts_from_a_policy():
    with pytest.raises(ValueError, match="only PPO"):
        RLConfig(algorithm="sac", init_from="bc.zip")


@pytest.mark.slow
def test_training_inside_the_filter_falls_far_less_often(tmp_path, short):
    """The same PPO budget with and without the filter (S_mu = 2.5): falls per training step."""
    falls = {}
    for on in (False, True):
        config = RLConfig(algorithm="ppo", env=short.replace(safety_filter=on, s_mu=2.5),
                          total_timesteps=2048, n_steps=512, checkpoint_every=0,
                          run_dir=str(tmp_path / str(on)))
        safety = train_rl(config).safety
        falls[on] = safety["falls"] / safety["steps"]
    assert falls[False] > 0.1  # an untrained policy slips a toe within a few steps
    assert falls[True] < 0.1 * falls[False]


def test_the_progress_bar_counts_every_environment_step_without_rich(tmp_path, short, capsys):
    config = RLConfig(env=short.replace(max_episode_steps=50), total_timesteps=64, n_steps=32, batch_size=32,
                      checkpoint_every=0, run_dir=str(tmp_path), progress_bar=True, net_arch=(16,))
    result = train_rl(config)   # SB3's own bar would raise ImportError: rich is not a dependency
    assert result.safety["steps"] == 64
    assert "64/64" in capsys.readouterr().err
