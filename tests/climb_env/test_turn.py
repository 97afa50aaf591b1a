"""The body's turn as the swinging toe follows it: low-pass filtered (climb_env.gait.TurnFilter)."""

import numpy as np
from scipy.spatial.transform import Rotation

from climb_env.gait import TurnFilter
from planner import rotation_matrix

DT = 1.0 / 30.0


def test_unfiltered_turn_is_the_rotation_from_planned_to_measured():
    planned = rotation_matrix([0.1, -0.2, 0.3])
    turn = np.array([0.01, -0.02, 0.005])
    measured = Rotation.from_rotvec(turn).as_matrix() @ planned
    np.testing.assert_allclose(TurnFilter(0.0, DT).update(measured, planned), turn, atol=1e-12)


def test_a_steady_turn_passes_and_a_rocking_one_is_damped():
    """A body held 18 mrad off its plan is followed within 1 % after five time constants; a body
    rocking +-1 deg at every step (15 Hz) moves the filtered turn by less than dt / (tau + dt) of it."""
    planned = np.eye(3)
    steady = TurnFilter(0.3, DT)
    pitched = rotation_matrix([0.0, 0.018, 0.0])
    steady.update(planned, planned)  # starts on its plan
    for _ in range(int(5 * 0.3 / DT) + 1):
        turn = steady.update(pitched, planned)
    assert abs(turn[1] - 0.018) < 0.01 * 0.018
    rocking = TurnFilter(0.3, DT)
    rocking.update(planned, planned)
    amplitude = np.radians(1.0)
    largest = 0.0
    for step in range(300):
        turn = rocking.update(rotation_matrix([0.0, amplitude * (-1) ** step, 0.0]), planned)
        largest = max(largest, abs(turn[1]))
    assert largest <= amplitude * DT / (0.3 + DT) + 1e-12
    assert largest > 0.5 * amplitude * DT / (0.3 + DT)  # the bound is tight, not vacuous
