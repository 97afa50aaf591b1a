"""Where tasks run does not change what they compute: local processes and Ray give the same
feasibility grid; bad backends are clear errors."""

import numpy as np
import pytest

from planner import Backend, InvalidInputError, feasibility_grid, parallel_map, wall_of


def test_processes_and_ray_map_in_order_and_unordered(local_ray):
    tasks = [3, 0, 4, 1, 5, 2, 0]   # wall_of: a function every worker can import (a test's cannot)
    for backend in (Backend(processes=1), Backend(processes=2), Backend("ray")):
        assert list(parallel_map(wall_of, tasks, backend)) == [wall_of(x) for x in tasks]
        assert sorted(parallel_map(wall_of, tasks, backend, ordered=False)) == sorted(map(wall_of, tasks))


def test_the_feasibility_grid_is_the_same_on_ray_and_on_local_processes(local_ray):
    grid = dict(alphas=[0.0, 30.0], mus=[0.3, 0.6, 1.0], rounds=1, climb=0.1, progress=False)
    local = feasibility_grid(**grid, processes=2)
    on_ray = feasibility_grid(**grid, backend=Backend("ray"))
    np.testing.assert_array_equal(local.labels, on_ray.labels)
    assert local.reasons == on_ray.reasons
    assert (local.labels == 0).any() and (local.labels != 0).any()  # the grid has both kinds of point


def test_bad_backends_say_what_to_change():
    with pytest.raises(InvalidInputError, match="one of"):
        Backend("dask")
    with pytest.raises(InvalidInputError, match="backend='ray'"):
        Backend("processes", address="auto")
    with pytest.raises(InvalidInputError, match="positive"):
        Backend(processes=0)
