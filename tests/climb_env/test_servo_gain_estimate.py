"""The servos' stiffness identified from the torques they report: a servo is a PD law, and the
set-points through the identified gains keep the body on its plan where the nominal ones let it sink."""

import math

import numpy as np
import pytest

from climb_env import EnvSettings, TwoWallClimbEnv
from climb_env.env.servo_gain_estimate import MIN_DEFLECTION, ServoGainEstimator

NOMINAL = np.array([100.0, 100.0, 100.0])
DAMPING, TAU_MAX = 1.0, 26.0


def _servo_reading(scale: float, rng: np.random.Generator):
    """One step of servos ``scale`` times as stiff as modelled: (torques, targets, angles, velocities)."""
    angles = rng.uniform(-1.0, 1.0, (6, 3))
    targets = angles + rng.uniform(-0.4, 0.4, (6, 3))
    velocities = rng.normal(0.0, 0.3, (6, 3))
    torques = np.clip(scale * NOMINAL * (targets - angles) - DAMPING * velocities, -TAU_MAX, TAU_MAX)
    return torques, targets, angles, velocities


def test_the_estimate_is_the_least_squares_factor_low_passed():
    """On an exact PD law the fit is the factor itself, clipped joints and all; the estimate moves
    towards it by the low-pass's blend each step."""
    rng = np.random.default_rng(0)
    estimator = ServoGainEstimator(NOMINAL, DAMPING, TAU_MAX, dt=1 / 30, time_constant=0.5)
    reading = _servo_reading(0.85, rng)
    assert np.any(np.abs(reading[0]) >= TAU_MAX)   # some joints saturated: left out of the fit
    estimator.update(*reading)
    assert estimator.scale == pytest.approx(1.0 + (1 - math.exp(-1 / 15)) * (0.85 - 1.0), rel=1e-12)
    for _ in range(300):
        estimator.update(*_servo_reading(0.85, rng))
    assert estimator.scale == pytest.approx(0.85, rel=1e-9)
    np.testing.assert_allclose(estimator.gains, np.tile(0.85 * NOMINAL, (6, 1)), rtol=1e-9)
    estimator.reset()
    assert estimator.scale == 1.0


def test_a_reading_without_a_usable_joint_or_finite_values_leaves_the_estimate():
    estimator = ServoGainEstimator(NOMINAL, DAMPING, TAU_MAX, dt=1 / 30, time_constant=0.5)
    still = np.zeros((6, 3))
    barely = np.full((6, 3), 0.5 * MIN_DEFLECTION)   # deflections too small to fit
    estimator.update(50.0 * barely, barely, still, still)
    assert estimator.scale == 1.0
    torques, targets, angles, velocities = _servo_reading(0.9, np.random.default_rng(1))
    torques[0, 0] = np.nan
    estimator.update(torques, targets, angles, velocities)
    assert estimator.scale == 1.0


@pytest.mark.parametrize("bad", [{"dt": 0.0}, {"time_constant": -1.0}, {"tau_max": math.nan},
                                 {"damping": -1.0}, {"stiffness": [100.0, 0.0, 100.0]}])
def test_bad_estimator_arguments_say_what_to_change(bad):
    arguments = {"stiffness": NOMINAL, "damping": DAMPING, "tau_max": TAU_MAX, "dt": 1 / 30,
                 "time_constant": 0.5, **bad}
    with pytest.raises(ValueError, match=f"{next(iter(bad))} must be"):
        ServoGainEstimator(**arguments)


@pytest.mark.parametrize("known", [{"known_servo_gains": True}, {"expert_knowledge": "privileged"}])
def test_identifying_gains_that_are_known_is_refused(known):
    with pytest.raises(ValueError, match="estimate_servo_gains must be False where the gains are known"):
        EnvSettings(estimate_servo_gains=True, **known)


def test_the_set_points_use_the_identified_gains_within_a_percent_after_two_seconds():
    """Servos drawn at 0.85 of nominal: after two seconds of the expert's climb the gains the
    set-points are computed with are the drawn ones within 1 %; without identification, the
    nominal ones."""
    randomize = {"mu": None, "payload": None, "stiffness_scale": (0.85, 0.85), "wall_gap": None}
    for identify in (True, False):
        env = TwoWallClimbEnv("parallel", randomize=randomize, estimate_servo_gains=identify)
        env.reset(seed=0)
        np.testing.assert_allclose(env.controller.joint_stiffness, NOMINAL)   # the model at the start
        for _ in range(60):
            env.step(env.expert_action())
        expected = 0.85 * NOMINAL if identify else NOMINAL
        np.testing.assert_allclose(np.broadcast_to(env.controller.joint_stiffness, (6, 3)),
                                   np.tile(expected, (6, 1)), rtol=0.01)
        env.close()


def test_the_weighing_expert_climbs_on_servos_softer_than_modelled_once_it_identifies_them():
    """The obstacle's randomised seed 0 (mu 0.98, 0.81 kg, servos at 0.82 of nominal): the expert
    that weighs its payload slips in round 5 through the nominal gains and climbs through the
    identified ones."""
    outcomes = {}
    for identify in (False, True):
        env = TwoWallClimbEnv("obstacle", randomize=True, expert_knowledge="estimated",
                              estimate_servo_gains=identify)
        env.reset(seed=0)
        assert env.drawn["stiffness_scale"] == pytest.approx(0.816, abs=1e-3)
        while True:
            _, _, terminated, truncated, info = env.step(env.expert_action())
            if terminated or truncated:
                break
        outcomes[identify] = info
        env.close()
    assert outcomes[True]["is_success"], outcomes[True].get("termination_reason")
    assert outcomes[False]["termination_reason"].startswith("slip")
