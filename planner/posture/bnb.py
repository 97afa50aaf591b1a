"""The project's own branch-and-bound over region assignments (``solver="bnb"``), each node's
convex relaxation solved by Clarabel."""

from __future__ import annotations

import functools
import heapq
import itertools
import time
from concurrent.futures import Future, ThreadPoolExecutor

import clarabel
import numpy as np
import scipy.sparse as sp
from threadpoolctl import ThreadpoolController

from planner.conic import clarabel_settings, status_of
from planner.posture.formulation import ROUND_SIZE, RPY, Formulation
from planner.posture.growth import ToeGrowth
from planner.posture.hulls import region_hull
from planner.posture.propagation import NodePropagator
from planner.posture.result import PosturePlan, found_plan, not_found_plan, time_to_within
from planner.posture.transitions import plane_coordinate, transition_flows
from planner.status import Status


class NodeSolver:
    """Solves the convex relaxation of a node (each toe in the hull of its allowed regions).

    Each (round, toe) gets a fixed block of hull rows, padded with repeated rows, and at most one
    plane equality (all-zero where the allowed regions lie on different planes, the steps' face
    and the wall below it), so every node has the same sparsity: one Clarabel solver is set up
    once and each node only updates A's values and b, which skips the set-up (~40 % of a node's
    time on the obstacle MICP; 1.5x per node on the steps), and the variables pinned by their
    bounds are eliminated (~12 %). Only regions whose hulls need more than one equality (none of
    the suite's) set each node up anew.

    Where a wall's regions lie on different planes the relaxation also carries each toe's path of
    regions as a flow (:mod:`planner.posture.transitions`): its columns follow x's, its
    conservation rows are equalities of every node, and a node bounds the weights of the regions
    it leaves out (right-hand sides again); ``transitions=False`` leaves them out (a benchmark's
    and a test's comparison).
    """

    def __init__(self, form: Formulation, transitions: bool = True) -> None:
        self.form = form
        n = form.n
        self.flows = transition_flows(form) if transitions else None
        flows = self.flows
        self.n_total = n + (flows.n_extra if flows is not None else 0)
        """Columns of a node's problem: x, then the flows' arcs."""
        self.cost = (flows.P, flows.c, flows.const) if flows is not None else (form.P, form.c, form.const)
        """The nodes' cost ``(P, c, const)`` over those columns."""
        self.P = sp.triu(2.0 * self.cost[0]).tocsc()
        n_total = self.n_total

        def wide(matrix):   # rows over x only, padded to every column of a node's problem
            return sp.hstack([matrix, sp.csr_matrix((matrix.shape[0], n_total - n))]).tocsr()
        # Only round 1's bounds and the rotation limits: the other bounds are implied by the step
        # rows (start +- j step), the hull rows (the wall's extent) and the cones (the reach), and
        # every row less makes each interior-point solve cheaper.
        keep = np.concatenate([np.arange(ROUND_SIZE)]
                              + [form.index(j, RPY) for j in range(2, form.rounds + 1)])
        eye = sp.identity(n_total, format="csr")[keep]
        steps = needed_step_rows(form)
        rows, rhs = [eye, -eye, wide(form.G[steps])], [form.ub[keep], -form.lb[keep], form.h[steps]]
        if form.is_mirror_symmetric():   # -sum_j pitch[j] <= 0, see Formulation.is_mirror_symmetric
            pitch = [form.index(j, RPY)[1] for j in range(1, form.rounds + 1)]
            rows.append(sp.csr_matrix((-np.ones(len(pitch)), ([0] * len(pitch), pitch)), shape=(1, n_total)))
            rhs.append(np.zeros(1))
        # the clearance rows, relaxed by their big-M except where a node fixes the toe's region
        # (:meth:`_clearance_b`): same rows in every node, only their right-hand sides change
        self.clearance_start = sum(block.shape[0] for block in rows)
        self.clearance_group, first = clearance_groups(form)
        rows.append(wide(form.C[first]))
        rhs.append(form.c_rhs[first] + form.clearance_big_m[first])
        self.clearance_rhs, self.clearance_relax = form.c_rhs[first], form.clearance_big_m[first]
        # the flows: each weight <= 1 where the node allows its region, else 0 (:meth:`_set_weight_bounds`),
        # and the arcs >= 0; their conservation rows are the equalities after the hulls'
        self.weight_start = sum(block.shape[0] for block in rows)
        if flows is not None:
            rows += [flows.weight_rows, flows.nonneg]
            rhs += [np.ones(flows.weight_rows.shape[0]), np.zeros(flows.nonneg.shape[0])]
            eq = flows.eq.tocoo()
            self.fixed_eq = (eq.row, eq.col, eq.data, flows.eq_rhs)
        else:
            self.fixed_eq = (np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0))
        key_index = {key: k for k, key in enumerate(form.candidates)}
        self.clearance_key = np.array([key_index[(j, leg)] for j, leg, _ in form.clearance_owner], dtype=int)
        self.clearance_region = np.array([r for _, _, r in form.clearance_owner], dtype=int)
        fixed = sp.vstack(rows).tocoo()
        self.fixed = (fixed.row, fixed.col, fixed.data, np.concatenate(rhs))
        # SOC blocks (radius; F x + g): s = b - A x with A = [0; -F], b = [radius; g]
        f = form.F.tocoo()
        soc_rhs = np.zeros(4 * len(form.socs))
        soc_rhs[0::4] = form.radius
        soc_rhs[(np.arange(len(form.g)) // 3) * 4 + 1 + np.arange(len(form.g)) % 3] = form.g
        self.soc = ((f.row // 3) * 4 + 1 + f.row % 3, f.col, -f.data, soc_rhs)
        self.n_soc = len(form.socs)
        self.settings = clarabel_settings(equilibrate=False, tolerance=1e-8)
        self.solves = 0
        self.keys = list(form.candidates)
        self.blocks: dict[tuple, tuple] = {}   # (key, allowed) -> (eq rows (k,3), eq rhs, ineq, rhs)
        self.hulls: dict[frozenset, tuple] = {}
        subsets = {key: [frozenset(c) for size in range(1, len(options) + 1)
                         for c in itertools.combinations(options, size)]
                   for key, options in form.candidates.items()}
        for key, options in subsets.items():
            for allowed in options:
                self._block(key, allowed)
        # A (round, toe) whose candidates lie on different planes has a plane equality for some
        # subsets and none for others (their hull is solid): those get all-zero equality rows, so
        # that every node has the same rows (a zero row of the zero cone constrains nothing).
        n_eq = {key: {len(self.blocks[(key, a)][1]) for a in options} for key, options in subsets.items()}
        self.fixed_structure = all(counts <= {0, 1} for counts in n_eq.values())
        self.ineq_size: dict | None = None
        if self.fixed_structure:
            self.eq_size = {key: max(counts) for key, counts in n_eq.items()}
            self.ineq_size = {key: max(len(self.blocks[(key, a)][3]) for a in options)
                              for key, options in subsets.items()}
            root = {key: frozenset(options) for key, options in form.candidates.items()}
            a, b, _ = self._assemble(root)
            self.base_vals, self.base_b = a[2], b.copy()
            a, b = self._prepare_reduction(a, b)
            self._prepare_updates(a)
            self.settings.presolve_enable = False   # presolve would change the rows between nodes
            self._root = (self.A.data.copy(), b.copy())
            solver = clarabel.DefaultSolver(self.P_free, self.q_free, self.A, b, self.cones, self.settings)
            self._instances: list[list] = [[solver, self._root]]   # [solver, the data it holds]
            if not solver.is_data_update_allowed():
                self.fixed_structure = False
            else:
                self._prepare_slices(root)

    def _clearance_b(self, allowed: dict) -> np.ndarray:
        """Right-hand sides of the clearance rows at a node: exact where the region of one of the
        row's owners is fixed (:func:`clearance_groups`)."""
        single = np.array([next(iter(allowed[key])) if len(allowed[key]) == 1 else -1 for key in self.keys])
        binding = np.zeros(len(self.clearance_rhs), dtype=bool)
        np.logical_or.at(binding, self.clearance_group, single[self.clearance_key] == self.clearance_region)
        return self.clearance_rhs + np.where(binding, 0.0, self.clearance_relax)

    def _block(self, key: tuple[int, int], allowed: frozenset) -> tuple:
        if (key, allowed) not in self.blocks:
            if allowed not in self.hulls:
                self.hulls[allowed] = region_hull([self.form.regions[r] for r in sorted(allowed)])
            c, d, e, f = self.hulls[allowed]
            self.blocks[(key, allowed)] = (e, f, c, d)
        return self.blocks[(key, allowed)]

    def _padded(self, key, allowed) -> tuple:
        e, f, c, d = self._block(key, allowed)
        if len(f) < self.eq_size[key]:
            e, f = np.zeros((self.eq_size[key], 3)), np.zeros(self.eq_size[key])
        pad = self.ineq_size[key] - len(d)
        if pad:
            c, d = np.vstack([c, np.repeat(c[-1:], pad, axis=0)]), np.concatenate([d, np.repeat(d[-1], pad)])
        return e, f, c, d

    def _assemble(self, allowed: dict) -> tuple:
        """(A as COO triplets, b, cones) of a node; rows: equalities, inequalities, cones."""
        form = self.form
        padded = self.ineq_size is not None
        pieces = [self._padded(key, allowed[key]) if padded else self._block(key, allowed[key])
                  for key in self.keys]
        rows, cols, vals, rhs = [], [], [], []
        offset = 0

        def add(matrix, vector, idx):
            nonlocal offset
            k = len(vector)
            rows.append(np.repeat(np.arange(k), 3) + offset)
            cols.append(np.tile(idx, k))
            vals.append(matrix.ravel())
            rhs.append(vector)
            offset += k

        def add_rows(triplets):   # rows that are the same in every node: (row, col, value, rhs)
            nonlocal offset
            r, c, v, b = triplets
            rows.append(r + offset)
            cols.append(c)
            vals.append(v)
            rhs.append(b)
            offset += len(b)

        for key, (e, f, _, _) in zip(self.keys, pieces):
            add(e, f, form.toe_index(*key))
        add_rows(self.fixed_eq)
        n_eq = offset
        add_rows(self.fixed)
        for key, (_, _, c_rows, d) in zip(self.keys, pieces):
            add(c_rows, d, form.toe_index(*key))
        n_ineq = offset - n_eq
        self._n_eq, self._n_ineq = n_eq, n_ineq
        add_rows(self.soc)
        coo = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))
        cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(n_ineq)] + [
            clarabel.SecondOrderConeT(4)] * self.n_soc
        b = np.concatenate(rhs)
        start = n_eq + self.clearance_start
        b[start:start + len(self.clearance_rhs)] = self._clearance_b(allowed)
        self._set_weight_bounds(b, n_eq, allowed)
        return coo, b, cones

    def _set_weight_bounds(self, b: np.ndarray, n_eq: int, allowed: dict) -> None:
        """A node's bounds on the flows' weights into ``b``, whose fixed block starts after ``n_eq`` rows."""
        if self.flows is not None:
            start = n_eq + self.weight_start
            b[start:start + len(self.flows.bounded)] = self.flows.weight_bounds(allowed)

    def _prepare_reduction(self, coo, b: np.ndarray) -> tuple[tuple, np.ndarray]:
        """Eliminate the variables whose bounds pin them (a toe's x on a flat wall: every candidate
        region of the toe lies on one plane x = const): fewer columns, and the rows left with no
        free entry (those planes, their bounds) dropped; each node then solves a smaller KKT system.
        """
        form = self.form
        rows, cols, vals = coo
        fixed = np.concatenate([form.ub - form.lb <= 1e-12, np.zeros(self.n_total - form.n, dtype=bool)])
        self.free = np.flatnonzero(~fixed)
        self.pinned = np.flatnonzero(fixed)
        self.t = form.lb[self.pinned]
        value = np.zeros(self.n_total)
        value[self.pinned] = self.t
        column_map = np.full(self.n_total, -1)
        column_map[self.free] = np.arange(len(self.free))
        n_linear = self._n_eq + self._n_ineq
        has_free = np.bincount(rows[column_map[cols] >= 0], minlength=len(b)) > 0
        keep_row = has_free | (np.arange(len(b)) >= n_linear)        # cone rows always stay
        residual = b - np.bincount(rows, weights=vals * value[cols], minlength=len(b))
        dropped = ~keep_row
        eq = np.arange(len(b)) < self._n_eq
        # a dropped row is the same in every node: violated, no node is feasible
        self.infeasible = bool(np.any(np.abs(residual[dropped & eq]) > 1e-9)
                               or np.any(residual[dropped & ~eq] < -1e-9))
        row_map = np.cumsum(keep_row) - 1
        self.keep_rows = np.flatnonzero(keep_row)
        self.pinned_entries = np.flatnonzero(fixed[cols])
        self.pinned_weight = value[cols[self.pinned_entries]]
        self.pinned_rows = rows[self.pinned_entries]
        self.keep_entries = np.flatnonzero(~fixed[cols] & keep_row[rows])
        n_eq = int(np.count_nonzero(keep_row[:self._n_eq]))
        n_ineq = int(np.count_nonzero(keep_row[self._n_eq:n_linear]))
        self.cones = [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(n_ineq)] + [
            clarabel.SecondOrderConeT(4)] * self.n_soc
        p_cost, c_cost, const_cost = self.cost
        p_full = p_cost.tocsr()
        p_free = p_full[self.free][:, self.free]
        self.P_free = sp.triu(2.0 * p_free).tocsc()
        self.q_free = c_cost[self.free] + 2.0 * (p_full[self.free][:, self.pinned] @ self.t)
        p_pinned = p_full[self.pinned][:, self.pinned]
        self.const_free = const_cost + float(self.t @ (p_pinned @ self.t) + c_cost[self.pinned] @ self.t)
        self.n_rows = len(b)
        reduced = (row_map[rows[self.keep_entries]], column_map[cols[self.keep_entries]],
                   vals[self.keep_entries])
        return reduced, self._reduce_b(vals, b)

    def _reduce_b(self, vals: np.ndarray, b: np.ndarray) -> np.ndarray:
        shift = np.bincount(self.pinned_rows, weights=vals[self.pinned_entries] * self.pinned_weight,
                            minlength=self.n_rows)
        return (b - shift)[self.keep_rows]

    def _prepare_updates(self, coo) -> None:
        rows, cols, vals = coo
        marker = np.arange(1, len(vals) + 1, dtype=float)
        shape = (int(rows.max()) + 1, len(self.free))
        # keep explicit zeros: build the CSC from the markers, then map values through them
        self.A = sp.csc_matrix((marker, (rows, cols)), shape=shape)
        self.perm = self.A.data.astype(int) - 1
        self.A.data = vals[self.perm]

    def _prepare_slices(self, root: dict) -> None:
        """Where each (round, toe)'s hull values and right-hand sides sit in the COO values and b
        (:attr:`base_vals`, :attr:`base_b`: the root's)."""
        self.val_slices, self.b_slices = {}, {}
        eq_offset, eq_rows = 0, sum(self.eq_size.values())
        ineq_offset = eq_rows + len(self.fixed_eq[3]) + len(self.fixed[3])
        val_eq, val_ineq = 0, 3 * eq_rows + len(self.fixed_eq[2]) + len(self.fixed[2])
        for key in self.keys:
            k = self.eq_size[key]
            self.val_slices[key] = [slice(val_eq, val_eq + 3 * k)]
            self.b_slices[key] = [slice(eq_offset, eq_offset + k)]
            val_eq, eq_offset = val_eq + 3 * k, eq_offset + k
        for key in self.keys:
            k = self.ineq_size[key]
            self.val_slices[key].append(slice(val_ineq, val_ineq + 3 * k))
            self.b_slices[key].append(slice(ineq_offset, ineq_offset + k))
            val_ineq, ineq_offset = val_ineq + 3 * k, ineq_offset + k
        self.flat: dict[tuple, tuple] = {}

    def _update_data(self, allowed: dict) -> tuple[np.ndarray, np.ndarray]:
        vals, b = self.base_vals.copy(), self.base_b.copy()
        for key in self.keys:
            cache_key = (key, allowed[key])
            if cache_key not in self.flat:
                e, f, c, d = self._padded(key, allowed[key])
                self.flat[cache_key] = (e.ravel(), f, c.ravel(), d)
            e, f, c, d = self.flat[cache_key]
            (ve, vi), (be, bi) = self.val_slices[key], self.b_slices[key]
            vals[ve], vals[vi], b[be], b[bi] = e, c, f, d
        n_eq = sum(self.eq_size.values()) + len(self.fixed_eq[3])
        start = n_eq + self.clearance_start
        b[start:start + len(self.clearance_rhs)] = self._clearance_b(allowed)
        self._set_weight_bounds(b, n_eq, allowed)
        return vals[self.keep_entries][self.perm], self._reduce_b(vals, b)

    def solve(self, allowed: dict[tuple[int, int], frozenset]) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(bound, x, extra) of the node's relaxation, ``extra`` the flows' columns, or None when
        it is infeasible."""
        if self.fixed_structure:
            if self.infeasible:
                return None
            self.solves += 1
            return self.result(self.load(0, allowed).solve())
        (rows, cols, vals), b, cones = self._assemble(allowed)
        a = sp.csc_matrix((vals, (rows, cols)), shape=(len(b), self.n_total))
        solution = clarabel.DefaultSolver(self.P, self.cost[1], a, b, cones, self.settings).solve()
        self.solves += 1
        if status_of(str(solution.status)) is not Status.OPTIMAL:
            return None
        x = np.asarray(solution.x)
        return float(solution.obj_val) + self.cost[2], x[:self.form.n], x[self.form.n:]

    def load(self, instance: int, allowed: dict) -> clarabel.DefaultSolver:
        """Clarabel solver number ``instance`` (one per thread that solves nodes; made when first
        asked for) holding the node's data, to be solved by its ``solve()`` (which releases the
        GIL) and read by :meth:`result`. Only where the nodes share one structure."""
        while len(self._instances) <= instance:   # a new instance starts from the root's data
            self._instances.append([clarabel.DefaultSolver(self.P_free, self.q_free, self.A, self._root[1],
                                                           self.cones, self.settings), self._root])
        solver, sent = self._instances[instance]
        vals, b = self._update_data(allowed)
        # only the entries that differ from the last node's: a full update of A costs
        # ~0.7 ms, most of a node's set-up, and successive nodes differ in a few toes' hulls
        changed_a, changed_b = np.flatnonzero(vals != sent[0]), np.flatnonzero(b != sent[1])
        solver.update(A=(changed_a, vals[changed_a]), b=(changed_b, b[changed_b]))
        self._instances[instance][1] = (vals, b)
        return solver

    def result(self, solution) -> tuple[float, np.ndarray, np.ndarray] | None:
        """:meth:`solve`'s answer from the Clarabel solution of a node :meth:`load` loaded."""
        if status_of(str(solution.status)) is not Status.OPTIMAL:
            return None
        x = np.empty(self.n_total)
        x[self.free], x[self.pinned] = np.asarray(solution.x), self.t
        return float(solution.obj_val) + self.const_free, x[:self.form.n], x[self.form.n:]

    def spread_key(self, extra: np.ndarray, allowed: dict) -> tuple[int, int] | None:
        """The (round, toe) whose flow weights are spread the most over its allowed regions (the
        smallest largest weight), or None where every weight is 0 or 1."""
        if self.flows is None:
            return None
        largest: dict = {}
        for (j, leg, _), weight in self.flows.weights(extra, self.form.n).items():
            if len(allowed[(j, leg)]) > 1:
                largest[(j, leg)] = max(largest.get((j, leg), 0.0), weight)
        key = min(largest, key=largest.get, default=None)
        return key if key is not None and largest[key] < 1.0 - 1e-6 else None


def clearance_groups(form: Formulation) -> tuple[np.ndarray, np.ndarray]:
    """The clearance rows of the same geometry as one (the group of each row, and each group's
    first row): the body's row of a region is owned by every toe that may stand on it, a hip's
    or a toe's by two rounds, so a node needs each once, exact when any of its owners is fixed
    (on the 12-round obstacle 762 rows are 316)."""
    c = form.C.tocsr()
    group, first, seen = np.empty(c.shape[0], dtype=int), [], {}
    for k in range(c.shape[0]):
        part = slice(c.indptr[k], c.indptr[k + 1])
        order = np.argsort(c.indices[part])
        key = (c.indices[part][order].tobytes(), np.round(c.data[part][order], 12).tobytes(),
               round(float(form.c_rhs[k]), 12))
        if key not in seen:
            seen[key] = len(first)
            first.append(k)
        group[k] = seen[key]
    return group, np.array(first, dtype=int)


def needed_step_rows(form: Formulation) -> np.ndarray:
    """Rows of ``form.G`` that can bind: a toe coordinate fixed by the one plane of all its
    candidate regions in both rounds (a vertical wall's x, say) cannot step."""
    fixed = {}
    for (j, leg), options in form.candidates.items():
        planes = {plane_coordinate(form.regions[r]) for r in options}
        if len(planes) == 1 and None not in planes:
            fixed[(j, leg)] = planes.pop()
    keep = []
    row = 0
    for j in range(2, form.rounds + 1):
        for k in range(ROUND_SIZE):
            leg, axis = (k - 6) // 3, (k - 6) % 3
            same = (k >= 6 and (j, leg) in fixed and fixed[(j, leg)] == fixed.get((j - 1, leg))
                    and fixed[(j, leg)][0] == axis)
            if not same:
                keep += [row, row + 1]
            row += 2
    return np.array(keep, dtype=int)


def propagate(form: Formulation, allowed: dict, boxes: dict, j: int, leg: int) -> bool:
    """Remove regions other rounds of ``leg`` cannot reach from round ``j``'s single region; False when
    some (round, leg) is left without a region."""
    (r,) = allowed[(j, leg)]
    low, high = boxes[r]
    for other in range(1, form.rounds + 1):
        if other == j or len(allowed[(other, leg)]) == 1 and other != j:
            continue
        reach = abs(other - j) * form.steps.toe
        keep = frozenset(q for q in allowed[(other, leg)]
                         if np.all(boxes[q][0] <= high + reach + 1e-12)
                         and np.all(boxes[q][1] >= low - reach - 1e-12))
        if not keep:
            return False
        allowed[(other, leg)] = keep
    return True


def warm_node(form: Formulation, root: dict, regions) -> dict | None:
    """The node that fixes each (round, toe) to the region a previous plan put it on (``regions``:
    rounds 1..M, 6 names each), or None where that plan does not fit this problem's candidates."""
    if len(regions) != form.rounds:
        return None
    index = {region.name: k for k, region in enumerate(form.regions)}
    node = {}
    for key in form.candidates:
        r = index.get(regions[key[0] - 1][key[1]])
        if r is None or r not in root[key]:
            return None
        node[key] = frozenset([r])
    return node


class Lookahead:
    """Solves, on helper threads, the nodes the best-first search will take next, while it goes on.

    Clarabel releases the GIL while it solves, so a node solved on a helper thread overlaps the
    search's own solve and its Python (branching, propagation). The search itself does not change:
    it takes its nodes in the same order and uses a look-ahead's relaxation only when it takes
    that node, so the plan, its proof and its node count are the same for any number of threads
    (each thread has its own Clarabel solver, loaded with the same data). A look-ahead is wasted
    where an incumbent found meanwhile prunes its node (the 12-round obstacle: 67 of its 90
    relaxations came from a helper, 4 look-aheads were wasted).
    """

    START_AFTER = 20
    """Relaxations the search solves alone before helpers start."""

    def __init__(self, solver: NodeSolver, threads: int) -> None:
        self.solver = solver
        usable = solver.fixed_structure and not solver.infeasible and threads > 1
        self.pool = ThreadPoolExecutor(threads - 1, thread_name_prefix="bnb") if usable else None
        self.idle = list(range(1, threads)) if usable else []
        """The solver instances free for a look-ahead (instance 0 is the search's own); a helper
        gives its instance back when its solve ends (the solution is a copy)."""
        self.pending: dict[int, Future] = {}
        """Per queued node (its counter), its look-ahead solve."""

    def take(self, counter: int, allowed: dict) -> tuple[float, np.ndarray, np.ndarray] | None:
        """The relaxation of the queued node ``counter``: its look-ahead's, else solved now."""
        if counter not in self.pending:
            return self.solver.solve(allowed)
        solution = self.pending.pop(counter).result()
        self.solver.solves += 1   # a relaxation the search used (the same count for any threads)
        return self.solver.result(solution)

    def launch(self, queue: list, threshold: float) -> None:
        """Start look-aheads on the best unsolved nodes of ``queue`` that bound below ``threshold``
        (those the search has not pruned yet), one per idle instance, once the search has solved
        :attr:`START_AFTER` nodes (on smaller searches, e.g. the steps' 13-30, helpers cost more in
        contention for the cores than they saved)."""
        if not self.idle or self.solver.solves < self.START_AFTER:
            return
        for bound, counter, allowed, solved, _ in heapq.nsmallest(len(self.pending) + 8, queue):
            if solved is not None or counter in self.pending or bound >= threshold:
                continue
            instance = self.idle.pop()   # only this thread takes; helpers give back (atomic list ops)
            solver = self.solver.load(instance, allowed)
            future = self.pool.submit(solver.solve)
            future.add_done_callback(lambda _, instance=instance: self.idle.append(instance))
            self.pending[counter] = future
            if not self.idle:
                return

    def __enter__(self) -> Lookahead:
        return self

    def __exit__(self, *exc) -> None:
        """Stop, once a look-ahead still solving has ended (at most one node's solve): no thread
        outlives the search (a process forked while one runs could inherit a held lock)."""
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


@functools.cache
def _blas() -> ThreadpoolController:
    """The BLAS libraries numpy and scipy loaded (found once: ~1 ms)."""
    return ThreadpoolController()


def solve_bnb(form: Formulation, rel_gap: float, time_limit: float, start: float,
              warm_start: PosturePlan | None = None, threads: int = 1) -> PosturePlan:
    """:func:`search` with BLAS on one thread: its matrices are small, and OpenBLAS's threads,
    spinning after each call, took the core a helper solves on (two node solves on two threads
    took 1.5x as long as one; 1.07x with BLAS on one thread) and a third more CPU time with one
    thread, for no gain in wall time."""
    with _blas().limit(limits=1, user_api="blas"):
        return search(form, rel_gap, time_limit, start, warm_start, threads)


def search(form: Formulation, rel_gap: float, time_limit: float, start: float,
           warm_start: PosturePlan | None = None, threads: int = 1) -> PosturePlan:
    """Branch-and-bound over the region of each toe in each round, each node solved by Clarabel.

    A node allows each (round, toe) a subset of its candidate regions; its relaxation puts the toe
    in the convex hull of that subset (:func:`_region_hull`, exact when the subset is one region),
    a convex QP with cones. Nodes are taken best bound first; a node's children inherit its bound
    and are only solved when taken (lazily), so children pruned by a better plan cost nothing.
    Branching splits the (round, toe) whose relaxed toe is farthest from every allowed region into
    single regions; fixing a region removes, in the toe's other rounds, the regions it cannot reach
    within the step bounds, and bound propagation (:class:`~planner.posture.propagation.NodePropagator`,
    at the root, and at every child where clearance rows couple the toes through the body) removes
    the regions the node's rows rule out and drops a child it proves infeasible before any solve;
    a subproblem reached again by fixing in another order is skipped. A child is queued with its
    parent's relaxation value plus the cost's least growth over the choices it fixes (each toe's
    move onto its region, and onto that region's clearance rows, which the child makes exact:
    :class:`~planner.posture.growth.ToeGrowth`): best-first never solves a child that this bound
    already puts above the plan. A plan is found when a node's relaxed toes all lie in allowed
    regions (its relaxation is then exact). Proven: the search stops when the best open bound is
    within ``rel_gap`` of the plan.

    ``warm_start``, a previous plan of the problem (a re-plan's current plan), seeds the search
    with its regions (:func:`warm_node`). ``threads`` > 1 solves the nodes the search takes next on
    helper threads meanwhile (:class:`Lookahead`): the same plan, sooner.

    Where the flows of :mod:`planner.posture.transitions` are in the relaxation, a node whose toes
    all lie in allowed regions may still bound below its plan's own cost (its weights spread over
    regions the toes are not on); it is then branched on the most spread weights.

    What it costs on the obstacle scenario, 8 rounds (48 binaries): 17 node solves of ~5 ms each;
    at 12 rounds (120 binaries) 90 of ~8-10 ms (174 before the propagation and the toe's growth
    bound, 103 before the clearance rows' growth, which saves 12 % over the suites' obstacles). Even
    with the optimum as the first incumbent (a warm start from the plan itself) the obstacles need
    as many relaxations: every one solved is a child of a node below the optimum, so a primal heuristic
    would not shorten the search, only a tighter bound would.
    Because the search is best-first, the first plan within 1 % comes near the end of the search
    (a rounding or diving heuristic found only plans 45 % worse, at the price of extra solves).
    With two helpers (``threads=3``) the 12-round obstacle took 1.35 s against 1.63 s alone in one
    run of the bench on a noisy 2-core host, 329 ms against 398 ms on a faster idle one (2026-12-24;
    docs/ARCHITECTURE.md, Solvers).
    """

    solver = NodeSolver(form)
    growth = None   # built when the search first branches: a root that is a plan needs none
    propagator = NodePropagator(form)
    boxes = propagator.boxes
    root = {key: frozenset(options) for key, options in form.candidates.items()}
    for (j, leg), options in list(root.items()):
        if len(options) == 1 and not propagate(form, root, boxes, j, leg):
            return not_found_plan(form, Status.INFEASIBLE, form.infeasible_reason(), "micp", "bnb", start)
    tightened = propagator.tighten(root)
    if tightened is None:
        return not_found_plan(form, Status.INFEASIBLE, form.infeasible_reason(), "micp", "bnb", start)
    root, root_bounds = tightened
    best: list = [np.inf, None, None]   # cost, x, choice
    history: list[tuple[float, float]] = []

    keys = list(form.candidates)
    toe_columns = np.array([form.toe_index(*key) for key in keys])          # (K, 3)
    region_a = [form.region_rows[r][0] for r in range(len(form.regions))]
    region_b = [form.region_rows[r][1] for r in range(len(form.regions))]

    def distances(x: np.ndarray) -> np.ndarray:
        """Largest row violation of every toe for every region, its clearance rows included, (K, R) [m]."""
        toes = x[toe_columns]
        table = np.stack([np.maximum((toes @ a.T - b).max(axis=1), 0.0)
                          for a, b in zip(region_a, region_b)], axis=1)
        if len(form.c_rhs):
            np.maximum.at(table, (solver.clearance_key, solver.clearance_region), form.C @ x - form.c_rhs)
        return table

    def branch_key(x: np.ndarray, allowed: dict):
        """The (round, toe) whose relaxed toe is farthest from all its allowed regions, or None."""
        table = distances(x)
        worst, worst_distance = None, 1e-6
        for k, key in enumerate(keys):
            regions = allowed[key]
            if len(regions) == 1:
                continue
            distance = min(table[k, r] for r in regions)
            if distance > worst_distance:
                worst, worst_distance = key, distance
        return worst

    def prune_above(cost: float) -> float:
        """The bound from which a node cannot improve on a plan of ``cost`` by more than rel_gap."""
        return cost - rel_gap * abs(cost) if np.isfinite(cost) else np.inf

    def record(cost: float, x: np.ndarray, allowed: dict) -> None:
        if cost < best[0]:
            table = distances(x)
            chosen = {key: min(sorted(allowed[key]), key=lambda r: table[k, r]) for k, key in enumerate(keys)}
            best[:] = [cost, x, chosen]
            history.append((time.perf_counter() - start, cost))

    if warm_start is not None and warm_start.found:
        # The previous plan's regions, fixed: one relaxation that is exact, the first incumbent,
        # so that every node it beats is pruned before it is solved.
        node = warm_node(form, root, warm_start.regions[1:])
        result = solver.solve(node) if node is not None else None
        if result is not None:
            record(form.cost_of(result[1]), result[1], node)
    counter = 0
    seen = {frozenset(root.items())}
    queue = [(-np.inf, counter, root, None, root_bounds)]
    lower_bound = -np.inf
    timed_out = False
    pruned_by_bound = False
    with Lookahead(solver, threads) as lookahead:
        while queue:
            if time.perf_counter() - start > time_limit:
                timed_out = True
                break
            # solved: (x, extra, its value)
            bound, node_id, allowed, solved, node_bounds = heapq.heappop(queue)
            lower_bound = bound
            if bound >= prune_above(best[0]):   # every node left is as bad: proven
                lower_bound = min(bound, best[0])
                pruned_by_bound = True
                break
            if solved is None:   # lazily solve the node when it is first taken
                lookahead.launch(queue, prune_above(best[0]))   # the next ones meanwhile
                result = lookahead.take(node_id, allowed)
                if result is None:
                    continue
                node_bound, x, extra = result
                counter += 1
                solved = (x, extra, node_bound)
                heapq.heappush(queue, (max(node_bound, bound), counter, allowed, solved, node_bounds))
                continue
            x, extra, node_value = solved
            worst = branch_key(x, allowed)
            if worst is None:   # every relaxed toe lies in an allowed region: a plan
                cost = form.cost_of(x)
                record(cost, x, allowed)
                # its cost is the bound unless the flows' weights are still spread (then the bound is
                # below the plan's own cost): branch on them
                worst = solver.spread_key(extra, allowed) if cost - bound > rel_gap * abs(cost) else None
                if worst is None:
                    continue
            if growth is None:
                growth = ToeGrowth(form, solver.cost[0])
            for r in sorted(allowed[worst]):
                child = dict(allowed)
                child[worst] = frozenset([r])
                if not propagate(form, child, boxes, *worst):
                    continue
                child_bounds = node_bounds
                if propagator.at_children:
                    tightened = propagator.tighten(child, node_bounds)
                    if tightened is None:
                        continue
                    child, child_bounds = tightened
                signature = frozenset(child.items())
                if signature in seen:   # the same subproblem, reached by fixing in another order
                    continue
                seen.add(signature)
                # the child's relaxation costs at least the node's plus the growth of the move onto
                # the worst of the choices it fixes (0.99: a margin for the node's solve tolerance)
                fixed = [(key, next(iter(child[key]))) for key in keys
                         if len(child[key]) == 1 and len(allowed[key]) > 1]
                least = max((max(growth.least_growth(key, x[form.toe_index(*key)], region),
                                  growth.least_clearance_growth(x, (*key, region)))
                             for key, region in fixed), default=0.0)
                counter += 1
                heapq.heappush(queue, (max(bound, node_value + 0.99 * least), counter, child, None,
                                       child_bounds))
            lookahead.launch(queue, prune_above(best[0]))
    if best[1] is None:
        if timed_out:
            return not_found_plan(form, Status.TIME_LIMIT, "the branch-and-bound found no plan within "
                                  "time_limit", "micp", "bnb", start, solver.solves)
        return not_found_plan(form, Status.INFEASIBLE, form.infeasible_reason(), "micp", "bnb", start,
                              solver.solves)
    if not timed_out and not pruned_by_bound:   # every node explored
        lower_bound = best[0]
    gap = max(best[0] - lower_bound, 0.0) / max(abs(best[0]), 1e-12)
    proven = not timed_out and gap <= rel_gap + 1e-12
    return found_plan(form, best[1], best[2], status=Status.OPTIMAL if proven else Status.FEASIBLE,
                      reason="" if proven else f"stopped ({Status.TIME_LIMIT}) at relative gap {gap:.2e}",
                      method="micp", solver="bnb", gap=gap, start=start,
                      time_to_first=time_to_within(history, best[0]), nodes=solver.solves)
