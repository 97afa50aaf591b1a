import gc
import os

import pybullet as pb
import pytest


def _resident_memory() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.fixture
def check_create_close_cycles():
    """Run ``cycle`` (create, use, close; returns its PyBullet client id) 100 times after a
    warm-up, and check that no client stays open and resident memory grows by less than
    ``max_growth`` [bytes]."""
    if not os.path.exists("/proc/self/statm"):
        pytest.skip("needs /proc to read memory use")

    def check(cycle, max_growth: float) -> None:
        def connected() -> list[int]:
            return [c for c in range(64) if pb.isConnected(c)]

        for _ in range(5):  # warm-up: first allocations of pybullet and numpy
            cycle()
        gc.collect()
        before, open_before = _resident_memory(), connected()
        clients = [cycle() for _ in range(100)]
        gc.collect()
        growth = _resident_memory() - before
        assert connected() == open_before  # PyBullet reuses freed ids: count the open ones too
        assert not any(pb.isConnected(c) for c in clients)
        assert growth < max_growth, f"resident memory grew by {growth / 1e6:.1f} MB over 100 cycles"

    return check
