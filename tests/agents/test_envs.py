"""EnvConfig: further EnvSettings fields reach every environment it makes, checked when it is made."""

import pytest

from agents import EnvConfig, make_env


def test_settings_reach_the_environment_and_the_config_stays_hashable():
    config = EnvConfig(scenario="parallel", settings={"swing_turn_phases": ["approach", "preload"],
                                                      "expert_realisation_margin": 2.5})
    assert config.settings == (("expert_realisation_margin", 2.5),
                               ("swing_turn_phases", ("approach", "preload")))
    assert hash(config) == hash(config.replace())  # a comparison keys its demonstrations by config
    timed = EnvConfig(settings={"timing": {"approach": 0.2}})  # a dict, as --set "timing={approach: 0.2}"
    assert hash(timed) == hash(timed.replace()) and dict(timed.settings)["timing"].approach == 0.2
    env = make_env(config)
    try:
        settings = env.unwrapped.settings
        assert settings.expert_realisation_margin == 2.5
        assert settings.swing_turn_phases == ("approach", "preload")
    finally:
        env.close()


def test_a_field_the_config_has_is_refused_in_settings_and_named():
    with pytest.raises(ValueError, match="mu are EnvConfig attributes"):
        EnvConfig(settings={"mu": 0.5})


def test_an_unknown_or_invalid_setting_fails_when_the_config_is_made():
    with pytest.raises(TypeError, match="unknown setting"):
        EnvConfig(settings={"expert_realisation_margins": 3.0})
    with pytest.raises(ValueError, match="EnvSettings.expert_realisation_margin"):
        EnvConfig(settings={"expert_realisation_margin": -1.0})


def test_the_filters_realisation_margin_reaches_the_filter_and_a_bad_one_is_refused():
    env = make_env(EnvConfig(scenario="parallel", safety_filter=True, filter_realisation_error="transient"))
    try:
        assert env.realisation_error == "transient" and env.measured_realisation
        assert env.realised_s_mu == 1.3   # the filter's own default
    finally:
        env.close()
    fixed = make_env(EnvConfig(scenario="parallel", safety_filter=True, filter_realisation_error=8.0,
                               filter_realised_s_mu=1.8))
    try:
        assert fixed.realisation_error == 8.0 and not fixed.measured_realisation
        assert fixed.realised_s_mu == 1.8 and fixed.realisation_radius == 8.0
    finally:
        fixed.close()
    plain = make_env(EnvConfig(scenario="parallel", safety_filter=True))
    try:
        assert plain.realisation_error is None
    finally:
        plain.close()
    for bad in ("transeint", -1.0, True):
        with pytest.raises(ValueError, match="filter_realisation_error"):
            EnvConfig(safety_filter=True, filter_realisation_error=bad)
    for bad in (0.5, 0.0):
        with pytest.raises(ValueError, match="filter_realised_s_mu"):
            EnvConfig(safety_filter=True, filter_realisation_error=8.0, filter_realised_s_mu=bad)
