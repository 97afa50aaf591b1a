import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import train  # noqa: E402

TINY = ["--scenario", "steps", "--rounds", "1", "--max-episode-steps", "30", "--no-progress"]


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as exit_:
        train.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for command in train.COMMANDS:
        assert command in out


def test_train_evaluate_and_compare_end_to_end(tmp_path, capsys):
    run = tmp_path / "ppo"
    assert train.main(["train", "--algorithm", "ppo", "--timesteps", "64", "--n-steps", "32",
                       "--batch-size", "32", "--safety-filter", "--checkpoint-every", "0",
                       "--run-dir", str(run), *TINY]) == 0
    assert (run / "model.zip").exists()
    assert "falls" in capsys.readouterr().out
    assert train.main(["evaluate", "--agent", str(run / "model.zip"), "--episodes", "1", "--filter", "on",
                       "--run-dir", str(tmp_path / "eval"), *TINY]) == 0
    assert "| model | on | 1 |" in (tmp_path / "eval" / "comparison.md").read_text()
    assert train.main(["compare", "--agents", "planner", f"ppo={run / 'model.zip'}", "random",
                       "--episodes", "1", "--run-dir", str(tmp_path / "cmp"), *TINY]) == 0
    table = (tmp_path / "cmp" / "comparison.md").read_text()
    for row in ("| planner | off", "| planner | on", "| ppo | off", "| ppo | on", "| random | off"):
        assert row in table


def test_set_gives_every_environment_an_env_settings_field():
    args = train.parse_args(["evaluate", "--set", "expert_realisation_margin=2", "--set",
                             "swing_turn_phases=[approach, preload]"])
    assert train._env_config(args).settings == (("expert_realisation_margin", 2),
                                                ("swing_turn_phases", ("approach", "preload")))
    with pytest.raises(TypeError, match="unknown setting"):
        train._env_config(train.parse_args(["evaluate", "--set", "no_such_field=1"]))


def test_demo_with_a_yaml_config(tmp_path, capsys):
    config = tmp_path / "demo.yaml"
    config.write_text(f"demo_episodes: 1\nepochs: 2\nepisodes: 1\nrun_dir: {tmp_path / 'demo'}\n")
    assert train.main(["demo", "--config", str(config), *TINY]) == 0
    out = capsys.readouterr().out
    assert "| planner (nominal) | off |" in out and "| bc | on |" in out
    assert (tmp_path / "demo" / "demos.npz").exists() and (tmp_path / "demo" / "bc.zip").exists()


def test_unknown_yaml_keys_are_an_error(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text("timestep: 10\n")
    with pytest.raises(SystemExit):
        train.main(["train", "--config", str(config)])
