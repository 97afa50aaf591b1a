"""The bound a branch-and-bound child is queued with before its solve is below its relaxation's
value: the parent's value plus the cost's growth over the child's toe move."""

import numpy as np
import pytest

from planner import PosturePlanner, terrain_suite
from planner.posture.bnb import NodeSolver
from planner.posture.growth import ToeGrowth


def _cases():
    suite = {entry.name: entry for entry in terrain_suite(seed=0)}
    return {name: (suite[name].terrain, suite[name].rounds) for name in ("obstacle-3", "steps-5")}


CASES = _cases()


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_child_costs_at_least_its_parent_plus_the_growth_over_its_toe_move(name):
    """For every region of a sample of the toes branched on at the root: the child's relaxation
    costs at least the root's plus ``least_growth``; on the steps, whose transition flows charge
    the toes' moves between the wall's planes linearly, the growth holds along the walls' planes
    (the plane coordinate flat) and still bounds children by their in-plane moves."""
    form = PosturePlanner().formulation(*CASES[name])
    solver = NodeSolver(form)
    growth = ToeGrowth(form, solver.cost[0])
    root = {key: frozenset(options) for key, options in form.candidates.items()}
    parent, x, _ = solver.solve(root)
    branched = [key for key in form.candidates if len(root[key]) > 1]
    assert branched
    raised = 0
    for key in branched[::5]:
        assert growth.growth[key] > 0.0, key
        toe = x[form.toe_index(*key)]
        for r in root[key]:
            child = solver.solve({**root, key: frozenset([r])})
            if child is None:
                continue
            least = growth.least_growth(key, toe, r)
            # 1e-6: the two interior-point solves' accuracy (a child fixing a region the parent's
            # toe already stands on costs the parent's value, measured up to 8e-7 below it)
            assert child[0] >= parent + 0.99 * least - 1e-6 * abs(parent), (key, form.regions[r].name)
            raised += least > 1e-6 * abs(parent)
    assert raised >= 3
    flows = solver.flows
    if name.startswith("steps"):
        assert flows is not None
        flat = [key for key in branched if growth.flat[key].any()]
        assert flat and all(key[1] in flows.legs for key in flat)
        assert all(growth.growth[key] > 0.0 for key in flat)
    else:
        assert not any(flat.any() for flat in growth.flat.values())


def test_the_growth_is_the_least_eigenvalue_of_the_toes_schur_complement():
    """On the obstacle (no flows: the cost strictly convex over the free columns), the growth of a
    toe is the least eigenvalue of P_tt - P_tr P_rr^-1 P_rt, computed here directly."""
    form = PosturePlanner().formulation(*CASES["obstacle-3"])
    hessian = NodeSolver(form).cost[0]
    growth = ToeGrowth(form, hessian)
    free = np.flatnonzero(form.ub - form.lb > 1e-12)
    dense = hessian.toarray()[np.ix_(free, free)]
    key = next(key for key in form.candidates if len(form.candidates[key]) > 1)
    toe = np.flatnonzero(np.isin(free, form.toe_index(*key)))
    rest = np.setdiff1d(np.arange(len(free)), toe)
    schur = dense[np.ix_(toe, toe)] - dense[np.ix_(toe, rest)] @ np.linalg.solve(
        dense[np.ix_(rest, rest)], dense[np.ix_(rest, toe)])
    assert growth.growth[key] == pytest.approx(np.linalg.eigvalsh(schur)[0], rel=1e-8)


def test_a_child_costs_at_least_its_parent_plus_the_growth_onto_its_clearance_rows():
    """On the obstacle, fixing a toe's region makes that region's clearance rows exact (the body and
    the leg on the region's side of the obstacle): for a sample of the root's toes and every region,
    the child's relaxation costs at least the root's plus ``least_clearance_growth``, and that bound
    is above the toe's own growth on some children (whose toe already stands on the region)."""
    form = PosturePlanner().formulation(*CASES["obstacle-3"])
    solver = NodeSolver(form)
    growth = ToeGrowth(form, solver.cost[0])
    root = {key: frozenset(options) for key, options in form.candidates.items()}
    parent, x, _ = solver.solve(root)
    raised = 0
    for key in [key for key in form.candidates if len(root[key]) > 1][::4]:
        toe = x[form.toe_index(*key)]
        for r in root[key]:
            child = solver.solve({**root, key: frozenset([r])})
            least = growth.least_clearance_growth(x, (*key, r))
            if child is None:
                continue
            assert child[0] >= parent + 0.99 * least - 1e-6 * abs(parent), (key, form.regions[r].name)
            raised += least > max(growth.least_growth(key, toe, r), 1e-6 * abs(parent))
    assert raised >= 3
