"""Bound propagation at a branch-and-bound node: the bounds on x that the node's linear rows imply,
the node proven infeasible without a solve when they contradict, and the candidate regions they
rule out removed.

The rows are those that hold for every plan of the node: the step rows, an outer box of each
workspace cone (each component of ``F x + g`` within the radius), each toe inside the bounding
box of its allowed regions, and, for a toe whose region the node fixes, that region's rows and its
clearance rows. Each row ``a . x <= b`` bounds each of its variables by what the others leave at
their most favourable bounds (feasibility-based bound tightening); a candidate region whose own
rows or clearance rows fail everywhere within the tightened bounds is ruled out.

On the obstacle climbs most infeasible nodes are a toe's clearance rows (the body below an
obstacle while that toe stands beneath it) against the body's step rows: what an interior-point
solve takes 5-10 ms to find infeasible, the propagation finds in about a millisecond, and the
regions it rules out are branchings never made (on the obstacle climbs of ``terrain_suite(0)``
42-108 relaxations instead of 90-175).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from planner.posture.formulation import Formulation

_TOL = 1e-9
"""Slack before a row counts as violated [m]: propagation must never cut a feasible plan."""


class NodePropagator:
    """Tightens one formulation's nodes (:meth:`tighten`); built once per branch-and-bound."""

    def __init__(self, form: Formulation, passes: int = 8, settle: float = 1e-4) -> None:
        """``passes``: at most this many sweeps over the rows per round of region removals (each
        sweep carries a bound one row further, e.g. one round along the body's step rows);
        ``settle``: the sweeps stop once no bound moves by more than this [m, rad]."""
        if passes < 1:
            raise ValueError(f"passes must be at least 1, got {passes}")
        self.form = form
        self.passes = passes
        self.settle = settle
        self.keys = list(form.candidates)
        self.owner: dict[tuple[int, int, int], int] = {}
        """(round, leg, region) -> its index among the choices."""
        rows, cols, vals, choice_rhs, choice_owner = [], [], [], [], []
        offset = 0
        for (j, leg), options in form.candidates.items():
            columns = form.toe_index(j, leg)
            for r in options:
                index = self.owner.setdefault((j, leg, r), len(self.owner))
                a, b = form.region_rows[r]
                rows.append(np.repeat(np.arange(len(b)), 3) + offset)
                cols.append(np.tile(columns, len(b)))
                vals.append(a.ravel())
                choice_rhs.append(b)
                choice_owner.append(np.full(len(b), index))
                offset += len(b)
        triplets = (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols)))
        choice_rows = [sp.csr_matrix(triplets, shape=(offset, form.n))]
        if form.C.shape[0]:
            choice_rows.append(form.C.tocsr())
            choice_rhs.append(form.c_rhs)
            choice_owner.append(np.array([self.owner[o] for o in form.clearance_owner], dtype=int))
        radius = np.broadcast_to(form.radius, len(form.socs)).repeat(3)
        always = [form.G, form.F, -form.F]
        always_rhs = [form.h, radius - form.g, radius + form.g]
        self.n_always = sum(len(b) for b in always_rhs)
        self.choice_rhs = np.concatenate(choice_rhs)
        self.choice_owner = np.concatenate(choice_owner)
        self.b = np.concatenate(always_rhs + [self.choice_rhs])
        a = sp.vstack(always + choice_rows).tocsr()
        a.sum_duplicates()
        a.eliminate_zeros()
        self.n_rows = a.shape[0]
        self.entry_row = np.repeat(np.arange(a.shape[0]), np.diff(a.indptr))
        self.entry_column = a.indices
        self.entry_value = a.data
        self.positive = self.entry_value > 0
        # each variable's bound from one sign of entries: a positive entry bounds it above, a
        # negative one below; each group sorted by column, so one reduceat per group and pass
        self.sides = []
        for mask in (self.positive, ~self.positive):
            entries = np.flatnonzero(mask)
            entries = entries[np.argsort(self.entry_column[entries], kind="stable")]
            columns, starts = np.unique(self.entry_column[entries], return_index=True)
            self.sides.append((entries, self.entry_row[entries], 1.0 / self.entry_value[entries],
                               columns, starts))
        self.boxes = {r: (region.vertices.min(axis=0), region.vertices.max(axis=0))
                      for r, region in enumerate(form.regions)}
        """Each region's bounding box ``(low, high)`` (3,) each [m]."""
        self.key_columns = np.array([form.toe_index(*key) for key in self.keys])     # (K, 3)
        self.key_index = {key: k for k, key in enumerate(self.keys)}
        self.owner_key = np.array([self.key_index[(j, leg)] for (j, leg, _) in self.owner], dtype=int)
        self.owner_region = np.array([r for (_, _, r) in self.owner], dtype=int)
        self._union_boxes: dict[frozenset, tuple] = {}
        self.at_children = form.C.shape[0] > 0
        """Whether tightening pays at every node, not only at the root: where clearance rows tie a
        toe's region to the body's position, fixing one toe's region bounds the body and through it
        the other toes (the obstacle climbs of ``terrain_suite(0)`` and ``(1)``: 27-56 % fewer
        relaxations than with the root's propagation alone); without them a child's propagation
        mostly bounds the fixed toe's own path, which :func:`~planner.posture.bnb.propagate` does
        already (no fewer relaxations on 19 of those suites' 25 other terrains that search, at
        about a quarter of a relaxation's time per node)."""

    def _union_box(self, regions: frozenset) -> tuple[np.ndarray, np.ndarray]:
        if regions not in self._union_boxes:
            low = np.min([self.boxes[r][0] for r in regions], axis=0)
            high = np.max([self.boxes[r][1] for r in regions], axis=0)
            self._union_boxes[regions] = (low - _TOL, high + _TOL)
        return self._union_boxes[regions]

    def _least_activity(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each entry's least contribution and each row's least value of ``a . x`` within the bounds."""
        at_least = np.where(self.positive, lo[self.entry_column], hi[self.entry_column])
        contribution = self.entry_value * at_least
        return contribution, np.bincount(self.entry_row, contribution, minlength=self.n_rows)

    def tighten(self, allowed: dict, bounds: tuple[np.ndarray, np.ndarray] | None = None
                ) -> tuple[dict, tuple[np.ndarray, np.ndarray]] | None:
        """The node with the regions its bounds rule out removed, and its bounds ``(lo, hi)`` on x
        [m, rad]; None when it has no plan. ``allowed``: each (round, toe)'s allowed regions;
        ``bounds``: a parent's (valid for the node, a subset of it), or None for the
        formulation's own."""
        form = self.form
        allowed = dict(allowed)
        lo, hi = (form.lb, form.ub) if bounds is None else bounds
        lo, hi = lo.copy(), hi.copy()
        active = np.zeros(len(self.owner), dtype=bool)
        changed_keys = range(len(self.keys))
        while True:
            boxes = [self._union_box(allowed[self.keys[k]]) for k in changed_keys]
            columns = self.key_columns[list(changed_keys)]
            lo[columns] = np.maximum(lo[columns], np.array([low for low, _ in boxes]))
            hi[columns] = np.minimum(hi[columns], np.array([high for _, high in boxes]))
            for k in changed_keys:
                regions = allowed[self.keys[k]]
                if len(regions) == 1:
                    active[self.owner[(*self.keys[k], next(iter(regions)))]] = True
            # a choice's rows bind only where the node fixes it
            b = np.concatenate([self.b[:self.n_always],
                                np.where(active[self.choice_owner], self.choice_rhs, np.inf)])
            (up, up_rows, up_inv, up_cols, up_starts), (dn, dn_rows, dn_inv, dn_cols, dn_starts) = self.sides
            up_b, dn_b = b[up_rows], b[dn_rows]
            for _ in range(self.passes):
                contribution, least = self._least_activity(lo, hi)
                if np.any(least > b + _TOL):
                    return None
                # a . x <= b bounds each variable by what the row's other entries leave at least
                upper = np.minimum.reduceat((up_b - least[up_rows] + contribution[up]) * up_inv, up_starts)
                lower = np.maximum.reduceat((dn_b - least[dn_rows] + contribution[dn]) * dn_inv, dn_starts)
                old_hi, old_lo = hi[up_cols], lo[dn_cols]
                hi[up_cols] = np.minimum(old_hi, upper + _TOL)
                lo[dn_cols] = np.maximum(old_lo, lower - _TOL)
                if np.any(lo > hi):
                    return None
                if max(np.max(old_hi - hi[up_cols]), np.max(lo[dn_cols] - old_lo)) < self.settle:
                    break
            # the least activities of the last pass's bounds, wider than the final ones: a row that
            # fails within them fails within the final bounds too
            failing = np.unique(self.choice_owner[least[self.n_always:] > self.choice_rhs + _TOL])
            changed = {}
            for owner in failing:
                key = self.keys[self.owner_key[owner]]
                regions = changed.get(key, allowed[key])
                if self.owner_region[owner] in regions:
                    changed[key] = regions - {self.owner_region[owner]}
            if any(not regions for regions in changed.values()):
                return None
            changed_keys = [self.key_index[key] for key in changed]
            for key, regions in changed.items():
                allowed[key] = frozenset(regions)
            if not changed_keys:
                return allowed, (lo, hi)
