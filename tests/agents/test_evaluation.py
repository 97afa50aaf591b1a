import numpy as np
from stable_baselines3 import PPO

from agents import (
    BCConfig,
    EnvConfig,
    ModelAgent,
    PlannerAgent,
    RandomAgent,
    evaluate,
    make_env,
    record,
    train_bc,
)
from agents.evaluation import comparison_table
from planner import Backend


def test_the_same_seeds_give_the_same_episodes(short):
    config = short.replace(randomize=True, max_episode_steps=60)
    first = evaluate(RandomAgent(seed=3), episodes=2, seed=11, env_config=config)
    second = evaluate(RandomAgent(seed=3), episodes=2, seed=11, env_config=config)
    for a, b in zip(first.episodes, second.episodes):
        assert (a.seed, a.steps, a.fell, a.cost_steps) == (b.seed, b.steps, b.fell, b.cost_steps)
        assert a.episode_return == b.episode_return and a.height_climbed == b.height_climbed


def test_planner_metrics_and_report(tmp_path, short):
    result = evaluate(PlannerAgent(), episodes=1, seed=0, env_config=short, run_dir=tmp_path)
    episode = result.episodes[0]
    assert episode.success and not episode.fell
    assert result.summary.success_rate == 1.0
    assert episode.height_climbed > 0.02  # one round of the steps plan climbs the body
    assert episode.min_s_mu >= 1.0  # the expert never slips by the measured friction ratio
    assert episode.time_per_step > 0
    table = (tmp_path / "comparison.md").read_text()
    assert "| planner | off | 1 | 100 % [" in table  # success with its 95 % interval
    assert result.summary.success.low < 1.0 == result.summary.success.high  # one episode rules out little
    assert episode.energy > 0  # the servos did work lifting the body
    assert (tmp_path / "comparison.png").stat().st_size > 1000
    assert (tmp_path / "episodes.json").exists()


def test_a_saved_model_reloads_and_evaluates_identically(tmp_path, short_env):
    demos = record(short_env, episodes=1, seed=1000)
    model, _ = train_bc(short_env, demos, BCConfig(epochs=5))
    path = ModelAgent(model).save(tmp_path / "bc")
    config = EnvConfig(scenario="steps", rounds=1, max_episode_steps=80)
    before = evaluate(ModelAgent(model, "bc"), episodes=2, seed=0, filter=True, env_config=config)
    after = evaluate(ModelAgent.load(path, "bc"), episodes=2, seed=0, filter=True, env_config=config)
    for a, b in zip(before.episodes, after.episodes):
        assert a.steps == b.steps and a.fell == b.fell and a.success == b.success
        np.testing.assert_allclose(a.episode_return, b.episode_return, rtol=1e-9)
        np.testing.assert_allclose(a.mean_filter_correction, b.mean_filter_correction, rtol=1e-9)


def test_table_lists_every_agent_and_filter_setting(short):
    config = short.replace(max_episode_steps=10)
    results = [evaluate(RandomAgent(), episodes=1, env_config=config, filter=f).summary
               for f in (False, True)]
    table = comparison_table(results).splitlines()
    assert len(table) == 4
    assert table[2].startswith("| random | off |") and table[3].startswith("| random | on |")


def test_the_intervals_are_wilsons_for_rates_and_a_bootstrap_for_means():
    from agents.statistics import mean_interval, rate_interval

    twenty = rate_interval(20, 20)
    assert twenty.value == 1.0 and twenty.high == 1.0 and 0.80 < twenty.low < 0.86  # Wilson: 0.839
    half = rate_interval(10, 20)
    assert half.low < 0.5 < half.high and half.overlaps(rate_interval(14, 20))
    assert not rate_interval(2, 20).overlaps(twenty)
    sample = np.random.default_rng(0).normal(1.0, 0.1, 40)
    ci = mean_interval(sample)
    assert ci.low < 1.0 < ci.high and ci.high - ci.low < 0.1  # about 4 standard errors wide
    assert mean_interval(sample) == ci  # seeded: reproducible
    assert mean_interval([2.0, 2.0, float("nan")]) == (m := mean_interval([2.0])) and m.low == m.high == 2.0


def test_a_model_trained_here_is_evaluated_the_same_on_worker_processes(short):
    config = short.replace(randomize=True, max_episode_steps=40)
    env = make_env(config)
    agent = ModelAgent(PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0, device="cpu"), "ppo")
    try:  # the model holds its environment (solvers that cannot be pickled): sent as its saved zip
        here = evaluate(agent, episodes=2, seed=5, env_config=config)
        there = evaluate(agent, episodes=2, seed=5, env_config=config, backend=Backend(processes=2))
    finally:
        env.close()
    for a, b in zip(here.episodes, there.episodes):
        assert (a.seed, a.steps, a.fell) == (b.seed, b.steps, b.fell)
        assert a.episode_return == b.episode_return


_AFTER_THREADED_TORCH = """
import torch
from stable_baselines3 import PPO
from agents import EnvConfig, ModelAgent, evaluate, make_env
from planner import Backend

torch.set_num_threads(2)
x = torch.randn(600, 600)
(x @ x).sum()  # the parent's intra-op thread pool is up, as after training a policy here
config = EnvConfig(scenario="steps", rounds=1, max_episode_steps=20)
env = make_env(config)
agent = ModelAgent(PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0, device="cpu"), "ppo")
result = evaluate(agent, episodes=2, seed=0, env_config=config, backend=Backend(processes=2))
env.close()
print("evaluated", len(result.episodes))
"""


def test_evaluating_on_worker_processes_after_multithreaded_torch_finishes():
    """A forked worker inherits torch's thread pool broken: its first multi-threaded operation hung
    for ever once the parent had run one (the tests' conftest runs torch single-threaded, which hid
    it). Run in a fresh interpreter, so that a hang fails this test instead of stalling the run."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _AFTER_THREADED_TORCH], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "evaluated 2" in done.stdout
