"""Where many independent tasks run: local processes (the default) or Ray, on this machine or a cluster.

Every study of the project (the feasibility grid, the margin study's terrain suite, the robustness
episodes, the evaluation of agents) is a list of independent, seeded tasks, so its results do not
depend on where they run. :func:`parallel_map` runs a module-level function over such a list:

* ``backend="processes"``: a :mod:`multiprocessing` pool on this machine (forked where the platform
  can: a spawned worker re-imports PyBullet, cvxpy and SCIP, seconds each);
* ``backend="ray"``: Ray tasks of one CPU each, on a local Ray started for the call (``address=None``)
  or on an existing cluster (``address="auto"`` on a cluster node, ``"ray://head:10001"`` from
  outside). Every node needs this package installed (``pip install twowall-climb[ray]``).

We use Ray rather than a scheduler of our own: it is what researchers scale RL with (RLlib, Tune),
and it brings the cluster's placement, retries and logs.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from planner.errors import InvalidInputError

BACKENDS = ("processes", "ray")


@dataclass(frozen=True)
class Backend:
    """Where :func:`parallel_map` runs its tasks.

    Attributes:
        name: ``"processes"`` or ``"ray"``.
        processes: local worker processes (default: all cores; 1 runs in the calling process).
            With Ray: the CPUs of the local Ray it starts (default: all cores); ignored on a cluster.
        address: an existing Ray cluster (``"auto"``, ``"ray://host:10001"``); None starts a local
            Ray for the call (or uses the one this process has already started).
    """

    name: str = "processes"
    processes: int | None = None
    address: str | None = None

    def __post_init__(self):
        if self.name not in BACKENDS:
            raise InvalidInputError(f"backend must be one of {BACKENDS}, got {self.name!r}")
        if self.processes is not None and (not isinstance(self.processes, int) or self.processes < 1):
            raise InvalidInputError(f"processes must be a positive integer, got {self.processes!r}")
        if self.address is not None and self.name != "ray":
            raise InvalidInputError("an address is a Ray cluster's: use backend='ray' with it")


def parallel_map(function: Callable[[Any], Any], tasks: Iterable, backend: Backend | None = None,
                 ordered: bool = True, max_tasks_per_worker: int | None = None,
                 initializer: Callable[[], None] | None = None) -> Iterator:
    """Yield ``function(task)`` for every task: in the tasks' order, or as they finish.

    Args:
        function: a module-level function (it is pickled to the workers).
        tasks: its arguments, one per call.
        backend: where to run (default: local processes on all cores).
        ordered: yield in the order of ``tasks`` (else as the results come).
        max_tasks_per_worker: replace a worker after this many tasks (PyBullet worlds leak a
            little); None keeps the workers.
        initializer: a module-level function each forked or spawned worker process runs before its
            first task, e.g. to make a library whose thread pool does not survive a fork
            single-threaded (torch: a forked worker's first multi-threaded operation hangs once the
            parent has run one). Not run in the calling process (one process) nor on Ray, whose
            workers are fresh processes.
    """
    backend = backend or Backend()
    tasks = list(tasks)
    if backend.name == "ray":
        yield from _ray_map(function, tasks, backend, ordered, max_tasks_per_worker)
        return
    processes = min(backend.processes or os.cpu_count() or 1, max(len(tasks), 1))
    if processes == 1:
        yield from map(function, tasks)
        return
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    pool = multiprocessing.get_context(method).Pool(processes, initializer=initializer,
                                                    maxtasksperchild=max_tasks_per_worker)
    try:
        yield from (pool.imap if ordered else pool.imap_unordered)(function, tasks)
    finally:
        pool.close()
        pool.join()


def ray_available() -> bool:
    """Whether Ray is installed (``pip install twowall-climb[ray]``)."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def start_ray(backend: Backend) -> None:
    """Connect to ``backend.address``, or start a local Ray, unless this process already has one."""
    if not ray_available():
        raise InvalidInputError("backend='ray' needs Ray: pip install 'twowall-climb[ray]' "
                                "(or use the default backend, local processes)")
    import ray

    if ray.is_initialized():
        return
    if backend.address is not None:
        ray.init(address=backend.address, log_to_driver=False)
    else:
        ray.init(num_cpus=backend.processes or os.cpu_count() or 1, include_dashboard=False,
                 log_to_driver=False)


def _ray_map(function, tasks, backend, ordered, max_tasks_per_worker):
    import ray

    start_ray(backend)
    options = {"num_cpus": 1}
    if max_tasks_per_worker:
        options["max_calls"] = max_tasks_per_worker
    remote = ray.remote(**options)(function)
    refs = [remote.remote(task) for task in tasks]
    finished = False
    try:
        if ordered:
            for ref in refs:
                yield ray.get(ref)
        else:
            pending = refs
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finished = True
    finally:
        if not finished:   # a consumer that stopped early, or a task that failed, leaves nothing running
            for ref in refs:
                ray.cancel(ref)


def add_backend_arguments(parser, processes_default: str = "all cores") -> None:
    """``--processes``, ``--backend`` and ``--address`` on an :mod:`argparse` parser (or group)."""
    parser.add_argument("--processes", type=int, default=None,
                        help="local worker processes, or the CPUs of a local Ray "
                             f"(default: {processes_default})")
    parser.add_argument("--backend", choices=BACKENDS, default="processes",
                        help="where the tasks run: local processes, or Ray "
                             "(pip install 'twowall-climb[ray]')")
    parser.add_argument("--address", default=None,
                        help="with --backend ray: an existing cluster ('auto' on one of its nodes, "
                             "'ray://head:10001'); default: a local Ray")


def backend_from(args) -> Backend:
    """The :class:`Backend` that :func:`add_backend_arguments`' options name."""
    if args.address is not None and args.backend != "ray":
        raise SystemExit("--address is a Ray cluster's: add --backend ray")
    return Backend(args.backend, args.processes, args.address)
