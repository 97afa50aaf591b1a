"""Facts about the reward, cost and termination functions, the slip bookkeeping and the action
mapping, on hand-made measurements."""

import math

import numpy as np
import pytest

from climb_env import ActionMapping, InvalidActionError
from climb_env.env import (
    ComPath,
    SlipTracker,
    effort_term,
    loaded_legs,
    measured_safety_factors,
    step_cost,
    termination_reason,
    tilt_angle,
    torque_excess,
)
from planner import contact_frames, rotation_matrix


def test_tilt_is_the_angle_of_the_relative_rotation(rng):
    planned = rotation_matrix(rng.uniform(-0.5, 0.5, 3))
    for angle in (0.0, 0.1, 1.0, 3.0):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        turn = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k  # Rodrigues
        assert tilt_angle(planned, planned @ turn) == pytest.approx(angle, abs=1e-6)


def test_safety_factors_are_the_least_margins_of_the_loaded_toes():
    legs = loaded_legs([True, True, True, False, True, True], [10.0, 20.0, 2.0, 50.0, 0.0, 30.0], 5.0)
    assert legs == [True, True, False, False, False, True]
    mu, normal, tangential = [1.0] * 6, [10.0, 20.0, 2.0, 50.0, 0.0, 30.0], [5.0, 5.0, 5.0, 1.0, 1.0, 10.0]
    s_mu, s_tau = measured_safety_factors(legs, mu, normal, tangential, peak_torque=13.0, tau_max=26.0)
    assert s_mu == pytest.approx(2.0) and s_tau == pytest.approx(2.0)  # 10 / 5 at toe 0, 26 / 13
    assert measured_safety_factors([False] * 6, mu, normal, tangential, 0.0, 26.0) == (0.0, 1e3)


def test_each_violation_costs_one():
    still = [0.0] * 6
    assert step_cost(still, 1e-3, peak_torque=10.0, tau_max=26.0, s_mu=1.5) == 0.0
    assert step_cost([0.0, 0.002, 0, 0, 0, 0], 1e-3, 10.0, 26.0, 1.5) == 1.0  # a slip
    assert step_cost(still, 1e-3, 26.0, 26.0, 1.5) == 1.0                     # a servo at its limit
    assert step_cost(still, 1e-3, 10.0, 26.0, 0.9) == 1.0                     # friction over-used


def test_termination_says_what_failed_first():
    slip = [0.0, 0.0, 0.04, 0.0, 0.0, 0.0]
    assert termination_reason(0.01, 0.1, [0.0] * 6, 0.15, 0.5, 0.03) == ""
    assert termination_reason(0.2, 0.1, slip, 0.15, 0.5, 0.03).startswith("fall: the body is 0.200 m below")
    assert termination_reason(0.01, 0.6, slip, 0.15, 0.5, 0.03).startswith("fall: the body is tilted 34.4")
    assert termination_reason(0.01, 0.1, slip, 0.15, 0.5, 0.03) == "slip: stance toe 2 slid 0.040 m"


def test_torque_excess_and_effort_count_what_is_above_and_in_stance():
    peaks = np.zeros((6, 3))
    peaks[1, 2], peaks[4, 0] = 0.9 * 26.0, 0.5 * 26.0
    assert torque_excess(peaks, 26.0, 0.8) == pytest.approx(0.1)
    values = [0.5] * 18
    in_stance = [True, False, False, False, False, True]
    assert effort_term(2.0, values, in_stance) == pytest.approx(-2.0 * 6 * 0.25)  # two legs, 6 entries


def test_progress_runs_from_zero_to_one_along_the_com_path():
    com = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.1, 0.1]])
    path = ComPath(com)
    assert path.progress(com[0], 0) == 0.0
    assert path.progress(com[2], 1) == pytest.approx(1.0)
    assert path.progress(np.array([0.05, 0.0, 0.05]), 0) == pytest.approx(0.25)  # off the path: projected
    assert path.progress(np.array([0.0, 0.0, -1.0]), 0) == 0.0                   # clamped to its segment


def test_a_held_toe_keeps_its_anchor_and_a_landing_toe_starts_from_zero():
    slip = SlipTracker()
    toes = [0.0] * 18
    slip.reset(toes)
    moved_toes = toes.copy()
    moved_toes[0] = 0.003   # toe 0 (held) slides 3 mm along x
    moved_toes[3] = 0.010   # toe 1 (landing) arrives 10 mm away
    offsets = np.array(slip.offsets(moved_toes)).reshape(12, 3)
    norms = np.linalg.norm(offsets, axis=1).tolist()
    slip.measured(moved_toes, norms[:6], norms[6:])
    loaded, before = [True] * 6, [True, False, True, True, True, True]
    moved, drift = slip.hold(loaded, before)
    assert moved[0] == pytest.approx(0.003) and drift[0] == pytest.approx(0.003)
    assert moved[1] == 0.0 and drift[1] == 0.0
    assert slip.anchors[3] == 0.010 and slip.anchors[0] == 0.0  # re-anchored where it landed
    assert slip.max_slip == pytest.approx(0.003)


def test_the_action_mapping_inverts_and_reports_bad_entries(rng):
    mapping = ActionMapping((0.0, 160.0), 80.0)
    frames = contact_frames(np.tile([1.0, 0.0, 0.0], (6, 1)))
    action = rng.uniform(-1, 1, 18)
    forces = mapping.to_forces(action.tolist(), frames)
    np.testing.assert_allclose(mapping.to_action(forces, frames), action, atol=1e-6)
    bad = np.zeros(18)
    bad[[4, 7]] = np.nan
    with pytest.raises(InvalidActionError, match="NaN") as caught:
        mapping.decode(bad)
    assert caught.value.bad_entries == (4, 7) and caught.value.shape == (18,)
