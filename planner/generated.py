"""A QOCO solver generated for one problem's sparsity pattern (``qocogen``), compiled and loaded
through ``ctypes``: the safety filter's most frequent SOCP solved in C without a generic solver's
per-iteration cost.

``qocogen`` writes a C interior-point solver specialised to the pattern (its KKT factorisation
unrolled). It is generated and compiled on first use and kept on disk, keyed by the pattern
(``TWOWALL_SOLVER_CACHE``, else ``~/.cache/twowall-climb/qoco``; ``python -m planner
build-solvers`` builds the filter's ahead of time). Without qocogen or a C compiler
:class:`GeneratedProblem` raises :class:`~planner.errors.SolverUnavailableError` saying so, and the
caller keeps Clarabel.

The problem is :class:`planner.conic.ClarabelProblem`'s: ``min 1/2 x^T P x + q^T x  s.t.
b - A x in K``, with K the zero cone (the first ``zero`` rows), the nonnegative orthant (the next
``nonnegative``) and 3-dimensional second-order cones (the rest), P a fixed diagonal. QOCO
detects no infeasibility: a problem it does not solve comes back not solved (``"MaxIterations"``
or ``"NumericalError"``), and the caller decides with Clarabel.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import io
import os
import shutil
import subprocess
import sysconfig
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from planner.conic import Solution
from planner.errors import SolverUnavailableError

MAX_ITERATIONS = 50
"""QOCO's iteration cap: the filter's problems take 7-12, and an infeasible one (which QOCO cannot
detect) then costs 50 iterations, not the default 200, before Clarabel decides."""
TOLERANCE = 1e-8
"""QOCO's absolute and relative stopping tolerance: Clarabel's gap and feasibility tolerances (QOCO's
default, 1e-7, left the projected forces 0.01 N from Clarabel's)."""
_STATUS = {1: "Solved", 2: "AlmostSolved", 3: "NumericalError", 4: "MaxIterations"}
_SHIM = """\
#include "qoco_custom.h"
static Workspace work;
static int loaded = 0;
__attribute__((visibility("default")))
int twowall_solve(double* A, double* b, double* G, double* h, double* c, double* x, int* iterations,
                  double* objective) {
    if (!loaded) {
        set_default_settings(&work);
        load_data(&work);
        work.settings.max_iters = %d;
        work.settings.abstol = work.settings.reltol = %g;
        loaded = 1;
    }
    update_A(&work, A); update_b(&work, b); update_G(&work, G); update_h(&work, h); update_c(&work, c);
    qoco_custom_solve(&work);
    for (int i = 0; i < work.n; ++i) x[i] = work.sol.x[i];
    *iterations = work.sol.iters;
    *objective = work.sol.obj;
    return work.sol.status;
}
"""
_CFLAGS = ("-O2",)  # -O1, -O3 and -Os measured the same in the filter (2026-12-22)
_SOURCES = ("cone.c", "kkt.c", "ldl.c", "qoco_custom.c", "utils.c", "shim.c")
_BUILD_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Where generated solvers are kept: ``TWOWALL_SOLVER_CACHE``, else ``~/.cache/twowall-climb/qoco``."""
    configured = os.environ.get("TWOWALL_SOLVER_CACHE")
    return Path(configured) if configured else Path.home() / ".cache" / "twowall-climb" / "qoco"


def compiler() -> str | None:
    """The C compiler to build with (``CC``, else Python's own, else ``cc``/``gcc``), or None."""
    candidates = [os.environ.get("CC"), (sysconfig.get_config_var("CC") or "").split(" ")[0], "cc", "gcc"]
    for candidate in candidates:
        if candidate and shutil.which(candidate):
            return candidate
    return None


class GeneratedProblem:
    """``min 1/2 x^T P x + q^T x  s.t.  b - A x in K`` solved by a QOCO solver generated for
    ``pattern`` (m, nx): the same interface as :class:`planner.conic.ClarabelProblem`.

    Args:
        pattern: every entry of A that may be non-zero (zeros included), (m, nx) bool.
        zero, nonnegative: how many rows are equalities, and how many after them inequalities;
            the rest are 3-dimensional second-order cones.
        p_diagonal: the fixed diagonal of P, (nx,).

    Raises :class:`~planner.errors.SolverUnavailableError` when qocogen or a C compiler is missing
    or the build fails (the message says which, and what to install).
    """

    def __init__(self, pattern: np.ndarray, zero: int, nonnegative: int, p_diagonal: np.ndarray) -> None:
        pattern = np.asarray(pattern, dtype=bool)
        m, nx = pattern.shape
        socs = m - zero - nonnegative
        if socs < 0 or socs % 3:
            raise ValueError(f"GeneratedProblem: {m} rows leave {socs} for 3-dimensional cones after "
                             f"{zero} equalities and {nonnegative} inequalities")
        self.n_variables, self.n_constraints = nx, m
        # each block's entries of the dense A (flat, C order) in CSC order: the generated data's
        cols, rows = np.nonzero(pattern[:zero].T)
        self._a_entries = rows * nx + cols
        cols, rows = np.nonzero(pattern[zero:].T)
        self._g_entries = (rows + zero) * nx + cols
        self._zero = zero
        # the solver reads and writes these buffers, their addresses passed once
        self._buffers = [np.zeros(len(self._a_entries)), np.zeros(zero), np.zeros(len(self._g_entries)),
                         np.zeros(m - zero), np.zeros(nx), np.zeros(nx)]
        self._iterations, self._objective = ctypes.c_int(), ctypes.c_double()
        self._arguments = [buffer.ctypes.data for buffer in self._buffers] + [
            ctypes.byref(self._iterations), ctypes.byref(self._objective)]
        self._solve = _load(pattern, zero, nonnegative, np.asarray(p_diagonal, dtype=float))

    def solve(self, a_dense: np.ndarray, b: np.ndarray, q: np.ndarray) -> Solution:
        """Solves with the dense ``a_dense`` (m, nx), ``b`` (m,) and the linear cost ``q`` (nx,)."""
        start = time.perf_counter()
        a_values, b_values, g_values, h_values, c_values, x = self._buffers
        flat = a_dense.reshape(-1)
        np.take(flat, self._a_entries, out=a_values)
        np.take(flat, self._g_entries, out=g_values)
        b_values[:], h_values[:], c_values[:] = b[:self._zero], b[self._zero:], q
        status = self._solve(*self._arguments)
        return Solution(_STATUS.get(status, "Unsolved"), x.copy(), self._objective.value,
                        self._iterations.value, time.perf_counter() - start)


def _load(pattern: np.ndarray, zero: int, nonnegative: int, p_diagonal: np.ndarray):
    """The compiled solver's entry point for this problem, built first if the cache has none."""
    settings = np.array([zero, nonnegative, MAX_ITERATIONS, TOLERANCE])
    key = hashlib.sha256(b"".join([np.packbits(pattern).tobytes(), np.array(pattern.shape).tobytes(),
                                   settings.tobytes(), p_diagonal.tobytes(), _qocogen_version().encode(),
                                   " ".join(_CFLAGS).encode()])).hexdigest()[:20]
    library = cache_dir() / key / f"qoco_{key}{sysconfig.get_config_var('SHLIB_SUFFIX') or '.so'}"
    with _BUILD_LOCK:
        if not library.exists():
            _build(library, pattern, zero, nonnegative, p_diagonal)
    try:
        # PyDLL keeps the GIL during the call: the solver's workspace is one static per library
        function = ctypes.PyDLL(str(library)).twowall_solve
    except OSError as error:
        raise SolverUnavailableError(f"the generated solver {library} does not load ({error}); delete "
                                     "it to build it again") from error
    function.restype = ctypes.c_int
    function.argtypes = [ctypes.c_void_p] * 6 + [ctypes.POINTER(ctypes.c_int),
                                                 ctypes.POINTER(ctypes.c_double)]
    return function


def _qocogen_version() -> str:
    try:
        from importlib.metadata import version
        return version("qocogen")
    except Exception:  # noqa: BLE001 -- not installed: _build says so
        return "none"


def _build(library: Path, pattern: np.ndarray, zero: int, nonnegative: int, p_diagonal: np.ndarray) -> None:
    """Generates the solver's C code with qocogen and compiles it into ``library``."""
    try:
        import qocogen
    except ImportError as error:
        raise SolverUnavailableError("the generated solver needs qocogen: pip install qocogen") from error
    cc = compiler()
    if cc is None:
        raise SolverUnavailableError("the generated solver needs a C compiler (none of $CC, cc, gcc "
                                     "found): install one, e.g. apt install gcc")
    m, nx = pattern.shape
    socs = (m - zero - nonnegative) // 3

    def block(rows: np.ndarray) -> sp.csc_matrix:  # ones on the pattern: its structure, no values
        return sp.csc_matrix(rows.astype(float))

    try:
        library.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=library.parent) as work:
            with contextlib.redirect_stdout(io.StringIO()):  # qocogen prints its progress
                qocogen.generate_solver(nx, m - zero, zero, sp.diags(p_diagonal, format="csc"),
                                        np.ones(nx), block(pattern[:zero]), np.ones(zero),
                                        block(pattern[zero:]), np.ones(m - zero), nonnegative, socs,
                                        np.full(socs, 3), output_dir=work, name="solver")
            source = Path(work) / "solver"
            (source / "shim.c").write_text(_SHIM % (MAX_ITERATIONS, TOLERANCE))
            built = Path(work) / library.name
            command = [cc, *_CFLAGS, "-shared", "-fPIC", "-fvisibility=hidden", "-o", str(built),
                       *(str(source / name) for name in _SOURCES), "-lm"]
            try:
                subprocess.run(command, check=True, capture_output=True, text=True, timeout=300)
            except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as error:
                output = getattr(error, "stderr", "") or ""
                raise SolverUnavailableError(f"compiling the generated solver with {cc} failed: {error}"
                                             f"{': ' + output[-500:] if output else ''}") from error
            os.replace(built, library)  # atomic: a process reading the cache sees all of it or none
    except OSError as error:
        raise SolverUnavailableError(f"the generated solver could not be written to {library.parent} "
                                     f"({error}): set TWOWALL_SOLVER_CACHE to a writable directory"
                                     ) from error
    except SolverUnavailableError:
        raise
    except Exception as error:  # noqa: BLE001 -- qocogen's own failure: the caller keeps Clarabel
        raise SolverUnavailableError(f"qocogen could not generate the solver: {type(error).__name__}: "
                                     f"{error}") from error
