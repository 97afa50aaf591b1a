"""Beyond one machine: evaluation episodes and training sweeps give the same results on Ray as
locally, and RLlib trains PPO on the environment as Gymnasium registers it."""

import numpy as np

from agents import RandomAgent, RLConfig, evaluate, sweep
from planner import Backend


def _same(a, b):
    return (a.seed, a.steps, a.fell, a.cost_steps, a.episode_return, a.min_s_mu) == \
        (b.seed, b.steps, b.fell, b.cost_steps, b.episode_return, b.min_s_mu)


def test_evaluation_episodes_are_the_same_here_on_processes_and_on_ray(short, local_ray):
    config = short.replace(randomize=True, max_episode_steps=60, safety_filter=True)
    runs = [evaluate(RandomAgent(seed=3), episodes=3, seed=5, env_config=config, backend=backend)
            for backend in (None, Backend(processes=2), Backend("ray"))]
    here = runs[0].episodes
    assert [e.seed for e in here] == [5, 6, 7]
    assert len({e.episode_return for e in here}) == 3  # three different episodes
    for other in runs[1:]:
        assert all(_same(a, b) for a, b in zip(here, other.episodes))


def test_a_sweep_trains_every_grid_point_the_same_on_ray_tune_as_locally(tmp_path, short, local_ray):
    base = RLConfig(env=short.replace(max_episode_steps=50), total_timesteps=128, n_steps=64,
                    checkpoint_every=0, net_arch=(32,))
    grid = {"seed": [0, 1]}
    local = sweep(RLConfig(**{**vars(base), "run_dir": str(tmp_path / "local")}), grid)
    on_ray = sweep(RLConfig(**{**vars(base), "run_dir": str(tmp_path / "ray")}), grid, Backend("ray"))
    assert [r["trial"] for r in on_ray] == ["seed=0", "seed=1"]
    for a, b in zip(local, on_ray):
        del a["model_path"], b["model_path"]   # each in its own folder
        assert a == b
        assert a["steps"] == 128
    assert (tmp_path / "ray" / "seed=1" / "model.zip").exists()
    assert "seed=1" in (tmp_path / "ray" / "sweep.md").read_text()


def test_rllib_trains_ppo_on_the_registered_environment(local_ray):
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (PPOConfig()
              # "package:id" lets every Ray worker import climb_env, which registers the id
              .environment("climb_env:TwoWallClimb-v0", env_config={"scenario": "parallel"})
              .env_runners(num_env_runners=1, rollout_fragment_length=64)
              .training(train_batch_size_per_learner=128, minibatch_size=64, num_epochs=1)
              .debugging(seed=0))
    algo = config.build_algo()
    try:
        before = [p.detach().clone() for p in algo.get_module().parameters()]
        for _ in range(2):
            result = algo.train()
        after = list(algo.get_module().parameters())
    finally:
        algo.stop()
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] == 256
    assert any(not np.allclose(a.detach().numpy(), b.numpy()) for a, b in zip(after, before))  # it learnt
