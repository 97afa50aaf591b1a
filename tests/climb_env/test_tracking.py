"""Closed-loop force tracking (climb_env.gait.ForceTracking), the expert's continuous fallback and
set-points through the servos' actual gains (known_servo_gains)."""

import numpy as np
import pytest

from climb_env import TwoWallClimbEnv
from climb_env.gait import ForceTracking
from planner import safety_factors


def test_the_correction_integrates_the_error_of_the_held_toes_only():
    tracking = ForceTracking(gain=0.25, limit=40.0)
    commanded = np.tile([100.0, 0.0, 20.0], (6, 1))
    measured = commanded - [8.0, 0.0, 4.0]  # every toe 8 N short in x, 4 N in z
    held = np.array([True, True, True, True, True, False])
    for _ in range(2):
        tracking.update(commanded, measured, held)
    np.testing.assert_allclose(tracking.correction[:5], np.tile([4.0, 0.0, 2.0], (5, 1)))
    np.testing.assert_array_equal(tracking.correction[5], 0.0)  # a toe off the wall winds nothing up
    np.testing.assert_array_equal(tracking.active_correction, tracking.correction)
    assert ForceTracking(gain=0.0, limit=40.0).active_correction is None  # off: nothing to add
    tracking.update(commanded, measured, ~held)  # toes 0-4 leave the wall: their corrections restart
    np.testing.assert_array_equal(tracking.correction[:5], 0.0)


def test_the_correction_is_bounded():
    tracking = ForceTracking(gain=1.0, limit=40.0)
    commanded, measured = np.zeros((6, 3)), np.tile([-300.0, 400.0, 0.0], (6, 1))
    tracking.update(commanded, measured, np.ones(6, bool))
    np.testing.assert_allclose(np.linalg.norm(tracking.correction, axis=1), 40.0)
    np.testing.assert_allclose(tracking.correction[0], [24.0, -32.0, 0.0])  # along the error


def _force_error(gain: float, steps: int = 150) -> float:
    """Median |commanded - measured| [N] of the toes on the wall while a leg swings (the body still),
    on servos 20 % softer than the controller's model."""
    env = TwoWallClimbEnv("parallel", force_tracking_gain=gain, randomize={"stiffness_scale": (0.8, 0.8)})
    env.reset(seed=0)
    errors = []
    for _ in range(steps):
        _, _, terminated, _, info = env.step(env.expert_action())
        assert not terminated, info.get("termination_reason")
        command = env.command
        if command.phase in ("retract", "move"):
            held = command.in_stance & env.sim.toe_contacts().in_contact
            errors += list(np.linalg.norm(env.controller.last_forces - env.measured_contact_forces(),
                                          axis=1)[held])
    env.close()
    assert errors
    return float(np.median(errors))


def test_tracking_realises_the_commanded_forces_on_servos_softer_than_modelled():
    open_loop, tracked = _force_error(0.0), _force_error(0.2)
    assert open_loop > 2.0  # the model error shows in the open loop
    assert tracked < 0.5 * open_loop


def test_where_the_loaded_planner_finds_nothing_the_expert_takes_the_safe_forces_nearest_its_command():
    # Every stance toe at exactly 20 N holds no robot (the weight needs ~3x that in friction): the
    # loaded planner is infeasible at every stance, so each step takes the fallback.
    env = TwoWallClimbEnv("parallel", expert_min_normal_force=20.0, expert_max_normal_force=20.0)
    env.reset(seed=0)
    optimum = env.expert_planners[-1]
    settings = optimum.settings
    distances, to_optimum = [], []
    for _ in range(40):
        stance, before = env.measured_stance(), env.controller.last_forces
        assert not env.expert_planners[0].solve(stance).found
        forces = env.action_to_forces(env.expert_action())
        factors = safety_factors(env.hexapod, stance, forces)
        assert factors.s_mu >= settings.s_mu * (1 - 1e-4) and factors.s_tau >= settings.min_s_tau * (1 - 1e-4)
        load = stance.external_wrench(env.hexapod)
        legs = stance.legs
        np.testing.assert_allclose(forces[legs].sum(axis=0), -load[:3], atol=1e-3)
        np.testing.assert_allclose(np.cross(stance.toes[legs] - stance.com, forces[legs]).sum(axis=0),
                                   -load[3:], atol=1e-3)
        # nearer the forces commanded now than the optimum the expert used to switch to
        distances.append(np.linalg.norm((forces - before)[legs]))
        to_optimum.append(np.linalg.norm((optimum.solve(stance).forces - before)[legs]))
        assert distances[-1] <= to_optimum[-1] + 1e-6
        env.step(env.expert_action())
    env.close()
    assert sum(distances) < 0.5 * sum(to_optimum)


def test_without_continuity_the_expert_falls_back_on_the_plan_problem_optimum():
    env = TwoWallClimbEnv("parallel", expert_min_normal_force=20.0, expert_max_normal_force=20.0,
                          expert_continuity=False)
    env.reset(seed=0)
    for _ in range(10):
        stance = env.measured_stance()
        optimum = env.expert_planners[-1].solve(stance).forces
        np.testing.assert_allclose(env.action_to_forces(env.expert_action()), optimum, atol=1e-3)
        env.step(env.expert_action())
    env.close()


def _realised(steps: int = 150, **settings) -> tuple[float, float]:
    """(median |commanded - measured| [N] of the toes on the wall, median distance of the body from
    its planned position [m]) over the first steps on servos 20 % softer than the planner's model,
    with the given EnvSettings fields."""
    env = TwoWallClimbEnv("parallel", randomize={"stiffness_scale": (0.8, 0.8)}, **settings)
    env.reset(seed=0)
    errors, sag = [], []
    for _ in range(steps):
        _, _, terminated, _, info = env.step(env.expert_action())
        assert not terminated, info.get("termination_reason")
        command = env.command
        held = command.in_stance & env.sim.toe_contacts().in_contact
        error = np.linalg.norm(env.controller.last_forces - env.measured_contact_forces(), axis=1)
        errors += list(error[held])
        sag.append(np.linalg.norm(env.sim.body_state().position - command.com))
    env.close()
    return float(np.median(errors)), float(np.median(sag))


@pytest.mark.parametrize("knowing", [{"known_servo_gains": True}, {"expert_knowledge": "privileged"}])
def test_set_points_through_the_servos_actual_gains_realise_the_commanded_forces(knowing):
    """Known servo gains (identified servos, or the privileged expert, which knows every drawn
    parameter) keep the body on its plan and the toes' forces on their commands."""
    nominal_error, nominal_sag = _realised()
    known_error, known_sag = _realised(**knowing)
    assert nominal_sag > 2e-3  # softer servos than modelled: the body sinks below its plan
    assert known_sag < 0.5 * nominal_sag  # 6.6 -> 0.9 mm measured
    assert known_error < 0.6 * nominal_error  # 3.7 -> 1.7 N measured


def test_known_servo_gains_change_nothing_where_the_servos_are_the_model():
    runs = []
    for known in (False, True):
        env = TwoWallClimbEnv("steps", known_servo_gains=known)
        observation, _ = env.reset(seed=0)
        trajectory = [observation]
        for _ in range(60):
            trajectory.append(env.step(env.expert_action())[0])
        env.close()
        runs.append(np.array(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])
