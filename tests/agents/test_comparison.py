import json

from agents import PRESETS, Budget, EnvConfig, Row, make_env, run_comparison

TINY = Budget(demo_episodes=1, bc_epochs=1, dagger_iterations=1, dagger_episodes=1, ppo_timesteps=64,
              sac_timesteps=64, episodes=1)


def test_the_randomized_preset_trains_and_evaluates_every_row(tmp_path):
    preset = PRESETS["randomized"]
    tiny = preset.replace(env=preset.env.replace(rounds=1, max_episode_steps=30), budget=TINY)
    table = run_comparison(tiny, tmp_path).read_text()
    for row in preset.rows:
        assert f"| {row.name} | {'on' if row.safety_filter else 'off'} | 1 |" in table, row
    assert "Budgets: 1 expert episodes" in table and "PPO 64 steps" in table
    saved = json.loads((tmp_path / "preset.json").read_text())
    assert saved["env"]["randomize"] is True and saved["budget"]["episodes"] == 1
    # every learner is saved where the next session can evaluate it again
    assert (tmp_path / "ppo_internal_filter" / "model.zip").exists()
    assert (tmp_path / "dagger" / "model.zip").exists()


def test_the_payload_teacher_preset_trains_its_students_in_the_nominal_environment(tmp_path):
    preset = PRESETS["payload-teacher"]
    assert preset.budget.episodes >= 100 and preset.env.randomize
    teachers = {row.name: row.teacher for row in preset.rows}
    assert teachers["dagger residual (payload teacher)"] == "payload" and teachers["dagger"] is None
    # the students are evaluated where the servo model and the expert are the nominal ones
    assert all(row.expert_knowledge == "nominal" for row in preset.rows if row.kind != "planner")
    tiny = preset.replace(env=preset.env.replace(rounds=1, max_episode_steps=30), budget=TINY)
    table = run_comparison(tiny, tmp_path).read_text()
    for row in preset.rows:
        assert f"| {row.name} | off | 1 |" in table, row
    assert (tmp_path / "dagger_residual_(payload_teacher)" / "model.zip").exists()


def test_the_estimated_preset_trains_its_rl_rows_with_the_weighing_expert_and_the_margin_filter():
    preset = PRESETS["randomized-estimated"]
    rl_rows = [row for row in preset.rows if row.kind in ("ppo", "sac")]
    assert len(rl_rows) == 5 and all(row.expert_knowledge == "estimated" for row in rl_rows)
    assert all(dict(row.settings) == {"estimate_servo_gains": True} for row in rl_rows)
    filtered = [row for row in rl_rows if row.safety_filter]
    assert len(filtered) == 3 and all(row.filter_realisation_error == 8.0 for row in filtered)
    env = make_env(filtered[0].env_config(preset.env.replace(rounds=1)))
    try:  # the environment a row trains in is the one it is evaluated in
        assert env.realisation_error == 8.0 and env.realised_s_mu == 1.8
        assert env.unwrapped.settings.expert_knowledge == "estimated"
        assert env.unwrapped.settings.action_mode == "residual"
        assert env.unwrapped.settings.estimate_servo_gains
    finally:
        env.close()


def test_a_rows_settings_join_the_worlds():
    world = EnvConfig(scenario="parallel", settings={"max_slip": 0.05, "estimate_servo_gains": False})
    row = Row("x", "planner", settings={"estimate_servo_gains": True})
    config = row.env_config(world)
    assert dict(config.settings) == {"max_slip": 0.05, "estimate_servo_gains": True}
    assert Row("x", "planner", settings=[("a", 1), ("b", 2)]) == Row("x", "planner",
                                                                      settings={"b": 2, "a": 1})
