"""The bound a branch-and-bound child is queued with before its solve: its parent's relaxation
value plus how much the cost must grow to move one toe onto the child's region.

For x the optimum of a node's convex relaxation and y any point of a subset of it (a child), the
cost ``f = y' P y + c' y + const`` satisfies ``f(y) >= f(x) + (y - x)' P (y - x)``: the gradient of
``f`` at x does not decrease towards any point of the node's convex set (first-order optimality),
and the rest is the quadratic's exact second-order term. Whatever the other variables do,
``(y - x)' P (y - x) >= d' S d >= growth |d|^2`` with ``d = y_toe - x_toe``, ``S`` the Schur
complement of ``P`` in that toe's columns and ``growth`` its least eigenvalue. A child puts the
toe on one region, so ``|d|`` is at least the toe's distance to that region.

A child also makes the clearance rows of its choice exact (a node relaxes them by their big-M
until it fixes an owner's region). For one such row ``c . y <= d`` that x violates by ``v``, the
least ``(y - x)' P (y - x)`` over the moves that satisfy it is ``v^2 / (c' P^-1 c)`` (the move along
``P^-1 c``). On the obstacle climbs this is what bounds a child whose toe already stands on its new
region but whose body or knee would cross the obstacle: 12 % fewer relaxations over the 25
obstacles of five suites (seeds 20261215, 0, 5, 1, 7), the same plans bit for bit.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from planner.posture.formulation import Formulation


class ToeGrowth:
    """The growth of a relaxation's cost in each (round, toe), and the least growth of a toe's
    move onto a region and onto the region's clearance rows.

    Columns the cost has no curvature in are left out of the Schur complement, and so are columns
    pinned by their bounds (neither adds to ``(y - x)' P (y - x)``, and a pinned column does not
    move): where the transition flows charge a toe's steps across the wall's planes linearly on
    their arcs, the toe's plane coordinate is such a column, and its distance to a region is then
    measured along the other axes only. Where the cost is not strictly convex over the remaining
    columns every growth is 0.

    Args:
        form: the formulation; its variable bounds say which columns are pinned.
        hessian: the cost's quadratic part ``P`` (``cost = x' P x + ...``) over at least the
            formulation's ``n`` columns (the flows' columns, past ``n``, carry no quadratic term).
    """

    def __init__(self, form: Formulation, hessian: sp.spmatrix) -> None:
        self.form = form
        free = np.flatnonzero(form.ub - form.lb > 1e-12)
        block = sp.csr_matrix(hessian)[:form.n, :form.n][free][:, free].toarray()
        curved = np.abs(block).max(axis=1) > 0.0
        flat = np.zeros(form.n, dtype=bool)
        flat[free[~curved]] = True
        free, block = free[curved], block[np.ix_(curved, curved)]
        self.growth: dict[tuple[int, int], float] = {}
        """Per (round, toe), the least eigenvalue of its Schur complement [cost / m^2]."""
        self.flat: dict[tuple[int, int], np.ndarray] = {}
        """Per (round, toe), which of its three coordinates are free without curvature, (3,) bool:
        the toe's move along them costs nothing the growth counts."""
        try:
            inverse = scipy.linalg.cho_solve(scipy.linalg.cho_factor(block), np.eye(len(free)))
        except np.linalg.LinAlgError:
            inverse = None
        position = np.full(form.n, -1)
        position[free] = np.arange(len(free))
        for key in form.candidates:
            columns = position[form.toe_index(*key)]
            self.flat[key] = flat[form.toe_index(*key)]
            picked = columns[columns >= 0]
            if inverse is None or not len(picked):
                self.growth[key] = 0.0
                continue
            # the least eigenvalue of S = ((P^-1)[toe, toe])^-1
            self.growth[key] = 1.0 / float(np.linalg.eigvalsh(inverse[np.ix_(picked, picked)]).max())
        self._curved_position = position
        """Each column's index among the curved free ones (-1: pinned or flat)."""
        self._flat_columns = flat
        self._inverse = inverse
        self._clearance = form.C.toarray() if form.C.shape[0] else None
        self._owners: dict[tuple[int, int, int], list[int]] = {}
        for k, owner in enumerate(form.clearance_owner):
            self._owners.setdefault(owner, []).append(k)
        self._owned: dict[tuple[int, int, int], tuple | None] = {}

    def _owned_rows(self, owner: tuple[int, int, int]) -> tuple | None:
        """The clearance rows of ``owner`` that a move must pay for, dense over their own columns,
        their right-hand sides and each row's ``1 / (c' P^-1 c)`` over the curved free columns
        (a row with a free column without curvature is left out: it moves for free; a pinned
        column's entries drop out: it does not move); None where there are none. Built when a
        child first fixes ``owner``."""
        if owner not in self._owned:
            rows = np.array(self._owners.get(owner, []), dtype=int)
            self._owned[owner] = None
            if len(rows) and self._inverse is not None:
                block = self._clearance[rows]
                columns = np.flatnonzero(np.any(block != 0.0, axis=0))
                block = block[:, columns]
                position = self._curved_position[columns]
                curved = position >= 0
                on_curved = block[:, curved]
                inverse = self._inverse[np.ix_(position[curved], position[curved])]
                quadratic = np.einsum("ij,ij->i", on_curved @ inverse, on_curved)
                usable = ~np.any(block[:, self._flat_columns[columns]] != 0.0, axis=1) & (quadratic > 1e-12)
                if usable.any():
                    self._owned[owner] = (columns, block[usable], self.form.c_rhs[rows[usable]],
                                          1.0 / quadratic[usable])
        return self._owned[owner]

    def least_clearance_growth(self, x: np.ndarray, owner: tuple[int, int, int]) -> float:
        """What a child that fixes toe ``owner[:2]`` on region ``owner[2]`` (an index of the
        formulation's regions) costs at least above its parent's relaxation at ``x`` [cost]: the
        child makes that choice's clearance rows exact (the parent relaxes them by their big-M),
        and moving x onto the worst violated one, ``c . x - d = v > 0``, costs at least
        ``v^2 / (c' P^-1 c)`` (the module docstring's bound, with the move along ``P^-1 c``)."""
        owned = self._owned_rows(owner)
        if owned is None:
            return 0.0
        columns, block, rhs, growth = owned
        excess = np.maximum(block @ x[columns] - rhs, 0.0)
        return float(np.max(excess * excess * growth))

    def least_growth(self, key: tuple[int, int], toe: np.ndarray, region: int) -> float:
        """What a child that puts toe ``key``, now at ``toe`` (3,) [m], on region ``region`` (an
        index of the formulation's regions) costs at least above its parent's relaxation [cost]:
        the growth times the square of the largest violation of the region's rows that leave the
        toe's flat axes out (unit normals: each violation is a distance the toe must move along the
        other axes; a pinned axis does not move). Solving the three-variable quadratic program
        ``min d' S d`` over the polygon exactly instead changed no child's fate on the suite's
        obstacles and steps (seeds 0, 1, 7)."""
        growth, flat = self.growth[key], self.flat[key]
        if growth <= 0.0:
            return 0.0
        rows, rhs = self.form.region_rows[region]
        usable = ~np.any(np.abs(rows[:, flat]) > 1e-12, axis=1)
        distance = max(float(np.max(rows[usable] @ toe - rhs[usable], initial=0.0)), 0.0)
        return growth * distance**2
