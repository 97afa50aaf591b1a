import numpy as np
import pytest

from planner import InvalidInputError, Status, plan_climb, scenarios
from planner.feasibility import (
    FORCE_FAILURE,
    KINEMATIC_FAILURE,
    SUCCESS,
    FeasibilityGrid,
    feasibility_grid,
    parse_range,
)

MUS = np.array([0.2, 0.4, 0.6, 0.8, 1.2])


@pytest.fixture(scope="module")
def grid() -> FeasibilityGrid:
    return feasibility_grid([0.0, 20.0, 40.0], MUS, rounds=1, climb=0.1, processes=2, progress=False)


def test_feasible_points_stay_feasible_at_higher_mu(grid):
    for row in grid.labels:
        feasible = row == SUCCESS
        first = np.argmax(feasible) if feasible.any() else len(row)
        assert np.all(feasible[first:]), row


def test_alpha_zero_matches_parallel_walls(grid):
    for j, mu in enumerate(MUS):
        parallel = plan_climb(scenarios.parallel(climb=0.1, mu=float(mu)), 1)
        assert grid.labels[0, j] == {"success": SUCCESS, "force_failure": FORCE_FAILURE,
                                     "kinematic_failure": KINEMATIC_FAILURE}[parallel.status]


def test_low_friction_is_a_force_failure_and_wide_angles_a_kinematic_failure(grid):
    assert grid.label(0.0, 0.2) == Status.FORCE_FAILURE
    assert grid.label(0.0, 1.2) == Status.SUCCESS
    assert grid.label(40.0, 1.2) == Status.KINEMATIC_FAILURE
    assert "workspace" in grid.reasons[2][-1] or "reach" in grid.reasons[2][-1]


def test_grid_saves_and_loads(grid, tmp_path):
    grid.save(tmp_path / "grid.json")
    loaded = FeasibilityGrid.load(tmp_path / "grid.json")
    np.testing.assert_array_equal(loaded.labels, grid.labels)
    np.testing.assert_array_equal(loaded.mus, grid.mus)
    grid.plot(tmp_path / "grid.png")
    assert (tmp_path / "grid.png").stat().st_size > 0


def test_ranges_parse_and_bad_ones_raise():
    np.testing.assert_allclose(parse_range("0:40:10"), [0, 10, 20, 30, 40])
    np.testing.assert_allclose(parse_range("0.2,0.5"), [0.2, 0.5])
    with pytest.raises(InvalidInputError):
        parse_range("0:1:0")
    with pytest.raises(InvalidInputError):
        feasibility_grid([0.0], [0.0])
