"""The command line: compare-plan agrees with the plan, demo writes a GIF, episodes and studies take
settings."""

import pytest

from climb_env.__main__ import main


def test_compare_plan_finds_the_simulated_forces_near_the_planned_ones(tmp_path, capsys):
    plot = tmp_path / "compare.png"
    assert main(["compare-plan", "--scenario", "parallel", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert "success" in out and plot.stat().st_size > 10_000
    median = float(out.split("median relative error ")[1].split(" %")[0])
    assert median < 15.0  # the stiffness model realises the planned normal forces within ~10 %
    # what execution adds to the commands (the expert's floor and cap move them off the plan on
    # purpose): the realised normal forces within 10 % of the commanded at the 90th percentile
    realised_p90 = float(out.split("simulated vs commanded ")[1].split("percentile ")[1].split(" %")[0])
    assert realised_p90 < 10.0  # 4.6 % measured


@pytest.mark.slow
def test_demo_writes_a_gif(tmp_path):
    from PIL import Image

    video = tmp_path / "out.gif"
    assert main(["demo", "--scenario", "parallel", "--video", str(video), "--every", "60"]) == 0
    with Image.open(video) as gif:
        assert gif.n_frames > 10 and gif.size == (320, 240)


def test_robustness_takes_environment_settings_and_refuses_a_misspelt_one_before_any_episode(tmp_path):
    with pytest.raises(TypeError, match="known_servo_gains"):   # the message lists the valid fields
        main(["robustness", "--seeds", "1", "--set", "known_servo_gain=true", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("command", ["demo", "compare-plan"])
def test_episode_commands_pass_settings_to_the_environment_and_refuse_a_misspelt_one(command):
    with pytest.raises(TypeError, match="swing_rotation_correction"):   # the valid fields are listed
        main([command, "--scenario", "parallel", "--set", "swing_rotation=true"])


@pytest.mark.parametrize("given, passed", [("transient", "transient"), ("measured", "measured"),
                                           ("4.5", 4.5), ("none", None)])
def test_robustness_passes_the_realisation_margin_to_the_filter(monkeypatch, tmp_path, given, passed):
    import climb_env.studies.robustness as study

    seen = {}

    def capture(*args, filter_options, **kwargs):
        seen.update(filter_options)
        raise RuntimeError("captured")  # the options are what is checked, not an episode

    monkeypatch.setattr(study, "robustness_study", capture)
    with pytest.raises(RuntimeError, match="captured"):
        main(["robustness", "--seeds", "1", "--realisation-error", given, "--out", str(tmp_path)])
    assert seen["realisation_error"] == passed


def test_robustness_refuses_an_unknown_realisation_margin_and_names_the_choices(capsys):
    with pytest.raises(SystemExit):
        main(["robustness", "--realisation-error", "sometimes"])
    assert "'none', 'measured', 'transient' or a force in N" in capsys.readouterr().err
