"""What a worker process of :func:`planner.parallel_map` runs first when its tasks use torch."""

from __future__ import annotations


def init_torch_worker() -> None:
    """Make torch single-threaded in a forked worker process, before its first task.

    torch's intra-op thread pool does not survive a fork: once the parent has run a multi-threaded
    operation (training a policy, say), a forked worker's first one hangs for ever. With one thread
    the worker never enters the pool; the networks here are small enough that one thread is what
    they would use anyway (``train.py`` runs single-threaded too).
    """
    import torch

    torch.set_num_threads(1)
