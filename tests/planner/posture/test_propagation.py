"""Facts about what the branch-and-bound knows of a node before solving it: bound propagation never
cuts a plan, what it rules out no relaxation admits, and it proves without a solve what an
interior-point solve finds infeasible."""

import numpy as np
import pytest

from planner import PosturePlanner, scenarios, terrain_suite
from planner.posture.bnb import NodeSolver
from planner.posture.propagation import NodePropagator

TOL = 1e-6  # [m], [rad]: the relaxation's solve tolerance is 1e-8


def _cases():
    suite = {entry.name: entry for entry in terrain_suite(seed=0)}
    return {"obstacle": (scenarios.obstacle(), scenarios.ROUNDS["obstacle"]),
            "obstacle-3": (suite["obstacle-3"].terrain, suite["obstacle-3"].rounds),
            "steps-5": (suite["steps-5"].terrain, suite["steps-5"].rounds)}


CASES = _cases()


def _root(form) -> dict:
    return {key: frozenset(options) for key, options in form.candidates.items()}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_optimal_plan_lies_within_every_bound_and_region_propagation_keeps(name):
    """The optimum's regions survive the root's propagation, and its postures lie within the
    bounds propagated at the root and at the node that fixes the optimum's regions."""
    terrain, rounds = CASES[name]
    planner = PosturePlanner()
    form = planner.formulation(terrain, rounds)
    plan = planner.plan(terrain, rounds)
    x = np.concatenate([np.concatenate([plan.com[j], plan.rpy[j], plan.toes[j].ravel()])
                        for j in range(1, rounds + 1)])
    index = {region.name: k for k, region in enumerate(form.regions)}
    chosen = {(j, leg): frozenset([index[plan.regions[j][leg]]]) for (j, leg) in form.candidates}
    propagator = NodePropagator(form)
    root, (lo, hi) = propagator.tighten(_root(form))
    assert all(chosen[key] <= root[key] for key in chosen)
    assert np.all(x >= lo - TOL) and np.all(x <= hi + TOL)
    at_plan = propagator.tighten(chosen, (lo, hi))
    assert at_plan is not None and at_plan[0] == chosen
    assert np.all(x >= at_plan[1][0] - TOL) and np.all(x <= at_plan[1][1] + TOL)


@pytest.mark.parametrize("name", ["obstacle", "obstacle-3"])
def test_a_region_propagation_rules_out_is_one_no_relaxation_admits(name):
    """Each region the root's propagation removes from a toe's candidates makes the node that
    fixes it infeasible for Clarabel too; on the obstacle climbs there are such regions (a toe
    beneath the obstacle while the body must already be above it)."""
    terrain, rounds = CASES[name]
    form = PosturePlanner().formulation(terrain, rounds)
    root = _root(form)
    tightened, _ = NodePropagator(form).tighten(root)
    removed = [(key, r) for key in root for r in root[key] - tightened[key]]
    assert removed
    solver = NodeSolver(form)
    for key, r in removed[:12]:
        assert solver.solve({**root, key: frozenset([r])}) is None, (key, form.regions[r].name)


def test_nodes_propagation_proves_infeasible_are_infeasible_relaxations():
    """Two toes of one round fixed to regions (below the obstacle and above it, say): every such
    node that propagation proves infeasible is one whose relaxation Clarabel finds infeasible, and
    propagation finds most of the infeasible ones without a solve."""
    terrain, rounds = CASES["obstacle-3"]
    form = PosturePlanner().formulation(terrain, rounds)
    propagator, solver = NodePropagator(form), NodeSolver(form)
    root, bounds = propagator.tighten(_root(form))
    j = next(j for j in range(rounds, 0, -1) if all(len(root[(j, leg)]) > 1 for leg in (0, 2)))
    proven = infeasible = 0
    for r0 in sorted(root[(j, 0)]):
        for r2 in sorted(root[(j, 2)]):
            node = {**root, (j, 0): frozenset([r0]), (j, 2): frozenset([r2])}
            by_propagation = propagator.tighten(node, bounds) is None
            by_solve = solver.solve(node) is None
            assert by_solve or not by_propagation, (form.regions[r0].name, form.regions[r2].name)
            proven += by_propagation
            infeasible += by_solve
    assert infeasible > 0 and proven >= infeasible / 2
