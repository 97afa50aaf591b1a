import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def local_ray():
    """A local Ray with 2 CPUs for the session (the Ray backend's tests; `pip install .[ray]`)."""
    ray = pytest.importorskip("ray", reason="the Ray backend's tests need `pip install -e .[dev]` (Ray)")
    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session", autouse=True)
def generated_solver_cache(tmp_path_factory):
    """The generated solvers the tests build go to a directory of the session, not the user's cache."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("TWOWALL_SOLVER_CACHE", str(tmp_path_factory.mktemp("qoco-cache")))
        yield
