"""The payload weighed from the measured contact forces: the walls carry the robot's whole weight."""

import math

import numpy as np
import pytest

from climb_env import TwoWallClimbEnv
from climb_env.env.payload_estimate import PayloadEstimator


def _forces_carrying(mass: float, gravity: float) -> np.ndarray:
    """Six toes' wall forces that hold ``mass`` [kg] up, unevenly shared, with squeeze along x."""
    share = np.array([0.1, 0.2, 0.15, 0.25, 0.2, 0.1])
    forces = np.zeros((6, 3))
    forces[:, 2] = share * mass * gravity
    forces[:, 0] = [80.0, 60.0, 70.0, -80.0, -60.0, -70.0]
    return forces


def test_the_estimate_follows_a_first_order_low_pass_to_the_carried_payload():
    estimator = PayloadEstimator(robot_mass=10.3, gravity=9.81, dt=1 / 30, time_constant=1.0)
    estimator.reset(0.0)
    forces = _forces_carrying(10.3 + 2.5, 9.81)
    for _ in range(30):   # one time constant
        estimator.update(forces)
    assert estimator.payload == pytest.approx(2.5 * (1 - math.exp(-1.0)), rel=1e-9)
    for _ in range(600):   # 21 time constants in all
        estimator.update(forces)
    assert estimator.payload == pytest.approx(2.5, rel=1e-6)


def test_the_estimate_is_never_negative_and_skips_a_non_finite_measurement():
    estimator = PayloadEstimator(robot_mass=10.3, gravity=9.81, dt=1 / 30, time_constant=0.5)
    estimator.reset(1.0)
    for _ in range(100):   # the walls carry less than the robot's own weight (it is falling)
        estimator.update(_forces_carrying(5.0, 9.81))
    assert estimator.payload == 0.0
    estimator.reset(1.0)
    estimator.update(np.full((6, 3), np.nan))
    assert estimator.payload == 1.0


@pytest.mark.parametrize("bad", [{"dt": 0.0}, {"time_constant": -1.0}, {"robot_mass": math.nan}])
def test_bad_estimator_arguments_say_what_to_change(bad):
    arguments = {"robot_mass": 10.3, "gravity": 9.81, "dt": 1 / 30, "time_constant": 1.0, **bad}
    with pytest.raises(ValueError, match=f"{next(iter(bad))} must be positive"):
        PayloadEstimator(**arguments)


def test_the_estimated_expert_weighs_the_drawn_payload_from_the_walls_forces():
    """On the parallel walls with 2.5 kg drawn (the plan made for none), after three seconds of the
    expert's climb the estimated stance carries the drawn payload within 0.25 kg, while the nominal
    one still carries none; the nominal mu and servo gains stay."""
    env = TwoWallClimbEnv("parallel", randomize={"mu": (0.8, 0.8), "payload": (2.5, 2.5),
                                                 "stiffness_scale": (0.9, 0.9)},
                          expert_knowledge="estimated")
    env.reset(seed=0)
    assert env.measured_stance().payload == env.plan.payload == 0.0
    for _ in range(90):
        env.step(env.expert_action())
    assert env.measured_stance().payload == pytest.approx(2.5, abs=0.25)
    assert env.measured_stance("nominal").payload == 0.0
    np.testing.assert_allclose(env.measured_stance().mu, env.measured_stance("nominal").mu)
    np.testing.assert_allclose(env.controller.joint_stiffness, env.plan.params.joint_stiffness)
    env.close()
