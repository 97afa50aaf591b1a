"""Transition flows: a tighter relaxation of the region choices of a toe across rounds, for the
branch-and-bound's nodes.

The node relaxation puts each toe of each round in the convex hull of its allowed regions
(:mod:`planner.posture.hulls`), the tightest relaxation for one toe in one round. Across rounds it
is weak where a wall's regions lie on different planes (the steps: the wall, the step's face
``thickness`` nearer, the wall again): a relaxed toe climbs straight up the wall's plane through
the step's height and never pays the two moves onto the face and off it, so the bound misses a
few per cent of the optimum and the search needed up to 2,700 nodes on the suite's steps.

For each such toe this module adds the path of its regions over the rounds as a flow: a flow
``f[j, r -> q] >= 0`` per pair of regions of rounds ``j-1`` and ``j`` that the toe's step bounds
can join (their boxes no farther apart than a step along any axis), one unit leaving the start's
region and what reaches ``(j, r)`` leaving it (conservation). What reaches ``(j, r)`` is the
weight ``w[j, r]``, how much of the toe is on ``r``; the toe's plane coordinate is
``sum_r w[j, r] x_r``, and its step cost along that coordinate is charged on the flows,
``W_S,x (x_q - x_r)^2 f[j, r -> q]``, instead of on the relaxed positions. At a plan (one region
per toe and round) the weights are 0 or 1 and this is the toe's own cost, so the bound stays
valid; with fractional weights it is at least the quadratic it replaces (Jensen). A node allowing
a toe only some regions bounds the weights of the others, ``w[j, r] <= 0``, so every node has the
same rows (only right-hand sides change).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from planner.legs import N_LEGS
from planner.posture.formulation import Formulation

_AXIS_TOL = 1e-12


def plane_coordinate(region) -> tuple[int, float] | None:
    """``(axis, value)`` when the region's plane is ``p[axis] == value`` (an axis-aligned wall), else
    None; the value rounded to 1e-12 m, so that regions of one wall plane compare equal."""
    normal, d = region.plane()
    axis = np.flatnonzero(np.abs(np.abs(normal) - 1.0) <= _AXIS_TOL)
    if axis.size != 1:
        return None
    a = int(axis[0])
    return a, round(float(d / normal[a]), 12)


@dataclass(frozen=True, eq=False)
class TransitionFlows:
    """The extra columns, rows and cost of the flows: one column per arc, after the formulation's
    ``n`` (a weight is the sum of the arcs into it, not a column of its own).

    Attributes:
        legs: the legs that have flows (their regions lie on more than one plane).
        arcs: per flow column (in order), ``(j, leg, r_from, r_to)``; round 1 leaves the start's region.
        into: the columns of the arcs into each ``(j, leg, r)``: their sum is the weight ``w[j, leg, r]``.
        bounded: the ``(j, leg, r)`` of a (round, toe) with more than one candidate, in the order
            of :attr:`weight_rows`.
        eq, eq_rhs: conservation and the plane coordinate, ``eq @ [x; flows] == eq_rhs``.
        nonneg: ``-f <= 0``, as rows over ``[x; flows]`` (right-hand side 0).
        weight_rows: ``w[j, leg, r] <= u`` for each of :attr:`bounded`; a node sets ``u`` to 1
            where it allows ``r``, else 0 (:meth:`weight_bounds`).
        P, c, const: the cost over ``[x; flows]`` with the flow legs' plane-coordinate steps on
            the arcs (the formulation's ``x' P x + c' x + const`` otherwise).
    """

    legs: tuple[int, ...]
    arcs: list
    into: dict
    bounded: list
    eq: sp.csr_matrix
    eq_rhs: np.ndarray
    nonneg: sp.csr_matrix
    weight_rows: sp.csr_matrix
    P: sp.csc_matrix
    c: np.ndarray
    const: float

    @property
    def n_extra(self) -> int:
        """Flow columns: one per arc."""
        return len(self.arcs)

    def weight_bounds(self, allowed: dict) -> np.ndarray:
        """``u`` of :attr:`weight_rows` at a node allowing ``allowed[(j, leg)]`` (frozensets of regions)."""
        return np.array([1.0 if r in allowed[(j, leg)] else 0.0 for (j, leg, r) in self.bounded])

    def weights(self, flows: np.ndarray, n: int) -> dict:
        """``w[j, leg, r]`` of a node's solution, from its flow columns ``flows`` (columns ``n..``)."""
        return {key: float(flows[np.asarray(columns) - n].sum()) for key, columns in self.into.items()}


def transition_flows(form: Formulation) -> TransitionFlows | None:
    """The flows of every leg whose candidate regions (the start's included) lie on more than one
    axis-aligned plane of the same axis; None when no leg has any (one plane per wall: the flows
    would add nothing)."""
    regions = form.regions
    index = {region.name: k for k, region in enumerate(regions)}
    planes = [plane_coordinate(region) for region in regions]
    legs = []
    for leg in range(N_LEGS):
        start = index[form.start_regions[leg]]
        used = {start} | {r for j in range(1, form.rounds + 1) for r in form.candidates[(j, leg)]}
        coordinates = {planes[r] for r in used}
        if None not in coordinates and len({a for a, _ in coordinates}) == 1 and len(coordinates) > 1:
            legs.append(leg)
    if not legs:
        return None
    n = form.n
    boxes = [(region.vertices.min(axis=0), region.vertices.max(axis=0)) for region in regions]
    step = form.steps.toe

    def joinable(low: np.ndarray, high: np.ndarray, q: int) -> bool:
        """Whether a toe in the box ``low..high`` can step into region ``q``'s box."""
        apart = np.maximum(np.maximum(boxes[q][0] - high, low - boxes[q][1]), 0.0)
        return bool(np.all(apart <= step + 1e-9))

    arcs = []
    for leg in legs:
        start_toe = form.start_toes[leg]   # round 1 steps from the toe itself (a measured one may be off)
        arcs += [(1, leg, index[form.start_regions[leg]], q) for q in form.candidates[(1, leg)]
                 if joinable(start_toe, start_toe, q)]
        for j in range(2, form.rounds + 1):
            arcs += [(j, leg, r, q) for r in form.candidates[(j - 1, leg)] for q in form.candidates[(j, leg)]
                     if joinable(*boxes[r], q)]
    n_total = n + len(arcs)
    into, out_of = {}, {}
    for k, (j, leg, r, q) in enumerate(arcs):
        into.setdefault((j, leg, q), []).append(n + k)
        out_of.setdefault((j - 1, leg, r), []).append(n + k)
    for leg in legs:   # a region no arc reaches has weight 0: an empty sum
        for j in range(1, form.rounds + 1):
            for q in form.candidates[(j, leg)]:
                into.setdefault((j, leg, q), [])

    rows, cols, vals, rhs = [], [], [], []

    def row(entries: list[tuple[int, float]], value: float) -> None:
        for col, val in entries:
            rows.append(len(rhs))
            cols.append(col)
            vals.append(val)
        rhs.append(value)

    bounded = []
    for leg in legs:
        axis = planes[index[form.start_regions[leg]]][0]
        for j in range(1, form.rounds + 1):
            if j == 1:   # one unit leaves the start's region
                row([(f, 1.0) for f in out_of.get((0, leg, index[form.start_regions[leg]]), [])], 1.0)
            else:        # what leaves (j-1, r) is what reached it
                for r in form.candidates[(j - 1, leg)]:
                    row([(f, 1.0) for f in out_of.get((j - 1, leg, r), [])]
                        + [(f, -1.0) for f in into[(j - 1, leg, r)]], 0.0)
            # the toe's plane coordinate is the weighted mean of its regions' planes
            row([(form.toe_index(j, leg)[axis], 1.0)]
                + [(f, -planes[q][1]) for q in form.candidates[(j, leg)] for f in into[(j, leg, q)]], 0.0)
            if len(form.candidates[(j, leg)]) > 1:
                bounded += [(j, leg, q) for q in form.candidates[(j, leg)]]
    eq = sp.csr_matrix((vals, (rows, cols)), shape=(len(rhs), n_total))
    flows = np.arange(n, n_total)
    nonneg = sp.csr_matrix((-np.ones(len(flows)), (np.arange(len(flows)), flows)),
                           shape=(len(flows), n_total))
    entries = [(k, f) for k, key in enumerate(bounded) for f in into[key]]
    weight_rows = sp.csr_matrix((np.ones(len(entries)), ([k for k, _ in entries], [f for _, f in entries])),
                                shape=(len(bounded), n_total))
    P, c, const = _cost(form, legs, planes, index, arcs, n_total)
    return TransitionFlows(tuple(legs), arcs, into, bounded, eq, np.array(rhs), nonneg, weight_rows,
                           P, c, const)


def _cost(form: Formulation, legs: list[int], planes: list, index: dict, arcs: list,
          n_total: int) -> tuple[sp.csc_matrix, np.ndarray, float]:
    """The formulation's cost without the flow legs' plane-coordinate step terms, those charged on
    the arcs instead (round 1 from the start toe's own coordinate, so a measured start is exact)."""
    on_arcs = [int(form.toe_index(j, leg)[planes[index[form.start_regions[leg]]][0]])
               for leg in legs for j in range(1, form.rounds + 1)]
    keep = ~np.isin(form.step_column, on_arcs)
    s_kept, e, w = form.S.tocsr()[keep], form.e[keep], form.w[keep]
    weighted = s_kept.T.multiply(w).tocsr()
    n = form.n
    P = sp.block_diag([weighted @ s_kept, sp.csc_matrix((n_total - n, n_total - n))]).tocsc()
    c = np.concatenate([2 * weighted @ e, np.zeros(n_total - n)])
    for k, (j, leg, r, q) in enumerate(arcs):
        axis, to = planes[q]
        before = form.start_toes[leg][axis] if j == 1 else planes[r][1]
        c[n + k] = form.weights.toe[axis] * (to - before) ** 2
    return P, c, float(w @ e**2)
