"""Facts about the posture planner: plans satisfy constraints A-D, solvers agree, failures explain."""

import dataclasses

import numpy as np
import pytest

from planner import (
    Hexapod,
    HexapodParams,
    InvalidInputError,
    PosturePlanner,
    PostureSettings,
    SolverUnavailableError,
    StartPosture,
    Status,
    StepBounds,
    Terrain,
    linearized_rotation,
    nearest_footholds,
    rotation_matrix,
    scenarios,
    terrain_suite,
)
from planner.posture import COM, bnb
from planner.posture.bnb import NodeSolver
from planner.posture.hulls import hull_3d, region_hull
from planner.posture.transitions import transition_flows

TOL = 1e-5  # [m], [rad]: solver feasibility tolerances are 1e-6 and below


def planner_with(**settings) -> PosturePlanner:
    """A posture planner with these :class:`PostureSettings` fields changed."""
    return PosturePlanner(settings=PostureSettings(**settings))


def _moved(terrain: Terrain, start_z: float, climb: float) -> Terrain:
    """The same walls with the start at height ``start_z`` and the goal ``climb`` above it [m]."""
    start = terrain.start_com.copy()
    start[2] = start_z
    goal = terrain.goal_com.copy()
    goal[2] = start_z + climb
    return Terrain(terrain.name, terrain.regions, terrain.boxes, start, goal, terrain.goal_rpy)


def _check_plan(terrain: Terrain, plan, planner: PosturePlanner, rotation=linearized_rotation, start=None):
    """Every constraint of the posture problem, checked from the plan alone (from ``start``, a
    :class:`StartPosture`, when given)."""
    assert plan.found, plan.reason
    params, steps = planner.params, planner.settings.steps
    centers, radius = params.workspace_centers(), params.workspace_radius
    m = plan.rounds
    if start is None:
        assert np.allclose(plan.com[0], terrain.start_com) and np.allclose(plan.rpy[0], 0.0)
    else:
        assert np.allclose(plan.com[0], start.com) and np.allclose(plan.rpy[0], start.rpy)
        assert np.allclose(plan.toes[0], start.toes) and plan.regions[0] == start.regions
    for j in range(0 if start is None else 1, m + 1):
        for leg in range(6):
            region = terrain.region(plan.regions[j][leg])
            assert region.wall == ("left" if leg < 3 else "right")
            assert region.contains(plan.toes[j, leg], tol=TOL), (j, leg, region.name)
        assert np.all(np.abs(plan.rpy[j]) <= steps.max_rotation + TOL)
    for j in range(1, m + 1):
        assert np.all(np.abs(plan.com[j] - plan.com[j - 1]) <= steps.com + TOL)
        assert np.all(np.abs(plan.rpy[j] - plan.rpy[j - 1]) <= steps.rpy + TOL)
        assert np.all(np.abs(plan.toes[j] - plan.toes[j - 1]) <= steps.toe + TOL)
        # the gait: each toe of round j is placed while the body is at pose j-1, then the body moves
        for body in (j - 1, j):
            hips = plan.com[body] + centers @ rotation(plan.rpy[body]).T
            assert np.all(np.linalg.norm(plan.toes[j] - hips, axis=1) <= radius + TOL), (j, body)
        _check_clearance(terrain, plan, params, j, rotation)


def _check_clearance(terrain: Terrain, plan, params: HexapodParams, j: int, rotation) -> None:
    """A leg whose toe is on a region with clearance half-spaces n . p <= d stays inside them:
    its hip and knee (at most a femur above the hip) at the step's and the push's body, the body's
    cylinder, and the toe where its swing starts and ends, each grown by its radius."""
    for leg in range(6):
        region = terrain.region(plan.regions[j][leg])
        for n, d in zip(region.clearance[:, :3], region.clearance[:, 3]):
            for body in (j - 1, j):
                hip = plan.com[body] + rotation(plan.rpy[body]) @ params.hip_positions()[leg]
                knee_top = hip + [0.0, 0.0, params.femur_length]
                for point in (hip, knee_top):
                    assert n @ point <= d - params.link_radius + TOL, (j, leg, body, region.name)
                extent = params.hip_radius * np.linalg.norm(n[:2]) + params.body_thickness / 2 * abs(n[2])
                assert n @ plan.com[body] + extent <= d + TOL, (j, leg, body, "body")
            for toe in (plan.toes[j - 1, leg], plan.toes[j, leg]):
                assert n @ toe <= d - params.toe_radius + TOL, (j, leg, "toe")


def test_linearised_rotation_is_within_3_percent_below_10_degrees(rng):
    for _ in range(2000):
        direction = rng.normal(size=3)
        angles = direction / np.linalg.norm(direction) * np.deg2rad(rng.uniform(0.0, 10.0))
        exact = rotation_matrix(angles)
        error = np.linalg.norm(linearized_rotation(angles) - exact) / np.linalg.norm(exact)
        assert error <= 0.03


def test_the_start_stance_is_on_the_walls_and_within_every_workspace():
    params = HexapodParams()
    for name, make in scenarios.BUILT_IN.items():
        terrain = make()
        footholds = nearest_footholds(terrain, terrain.start_com, params=params)
        assert np.all(footholds.distances <= params.workspace_radius), name
        for toe, region in zip(footholds.toes, footholds.regions):
            assert terrain.region(region).contains(toe)


def test_remembered_footholds_are_those_of_the_walls_and_pose_asked_for():
    # nearest_footholds remembers its answers by geometry: a caller that changes what it got back,
    # or walls moved by a millimetre, must not get another terrain's footholds
    terrain = scenarios.steps()
    first = nearest_footholds(terrain, terrain.goal_com)
    first.toes[:] = 0.0
    again = nearest_footholds(terrain, terrain.goal_com)
    for toe, region in zip(again.toes, again.regions):
        assert terrain.region(region).contains(toe)
    moved = scenarios.steps(gap=scenarios.WALL_GAP + 0.002)
    shifted = nearest_footholds(moved, terrain.goal_com)
    np.testing.assert_allclose(np.abs(shifted.toes[:, 0]) - np.abs(again.toes[:, 0]), 0.001, atol=1e-12)


SHORT_CASES = {
    # scenario: (start height [m], climb [m], rounds); short horizons, through each scenario's regions
    "parallel": (0.5, 0.2, 2),
    "angled": (0.5, 0.2, 2),
    "steps": (0.75, 0.25, 3),
    "obstacle": (0.5, 0.2, 2),
}


@pytest.mark.parametrize("name", sorted(SHORT_CASES))
def test_each_scenario_plans_a_short_horizon_that_satisfies_every_constraint(name):
    start_z, climb, rounds = SHORT_CASES[name]
    terrain = _moved(scenarios.by_name(name), start_z, climb)
    planner = planner_with(time_limit=60)
    plan = planner.plan(terrain, rounds)
    assert plan.status == Status.OPTIMAL and plan.gap <= 1e-4
    _check_plan(terrain, plan, planner)
    assert plan.com.shape == (rounds + 1, 3) and plan.toes.shape == (rounds + 1, 6, 3)
    assert plan.n_continuous == 24 * rounds
    assert plan.com[-1, 2] > plan.com[0, 2] + 0.1  # it climbs


def test_steps_plan_puts_toes_on_the_step_faces():
    terrain = _moved(scenarios.steps(), 0.75, 0.25)
    plan = PosturePlanner().plan(terrain, 3)
    used = {name for row in plan.regions for name in row}
    assert {"left step", "right step"} <= used
    assert plan.n_binary > 0


def test_micp_and_nlp_agree_when_rotations_are_small():
    terrain = _moved(scenarios.angled(10.0), 0.5, 0.2)
    planner = PosturePlanner()
    micp = planner.plan(terrain, 2)
    nlp = planner_with(method="nlp").plan(terrain, 2, assignment=micp.regions[1:], warm_start=micp)
    assert nlp.found and nlp.method == "nlp"
    assert np.max(np.abs(micp.rpy)) < np.deg2rad(2.0)
    _check_plan(terrain, nlp, planner, rotation=rotation_matrix)
    assert nlp.cost == pytest.approx(micp.cost, rel=1e-3)
    assert np.allclose(nlp.com, micp.com, atol=2e-3)
    assert np.allclose(nlp.toes, micp.toes, atol=5e-3)


def test_nlp_without_assignment_uses_the_micp_regions():
    terrain = _moved(scenarios.parallel(), 0.5, 0.2)
    plan = planner_with(method="nlp").plan(terrain, 2)
    assert plan.found and plan.solver == "ipopt"
    _check_plan(terrain, plan, PosturePlanner(), rotation=rotation_matrix)


def test_an_unreachable_goal_is_reported_with_the_rounds_needed():
    terrain = scenarios.parallel(climb=1.0)   # 1 m at 0.1 m per round needs 10 rounds
    plan = PosturePlanner().plan(terrain, 4)
    assert not plan.found and plan.status == Status.UNREACHABLE_GOAL
    assert "at least 10 rounds" in plan.reason
    assert np.all(np.isnan(plan.com))


def test_walls_out_of_reach_are_reported_as_no_contact():
    plan = PosturePlanner().plan(scenarios.parallel(gap=2.0), 3)
    assert not plan.found and plan.status == Status.NO_CONTACT
    assert "LF" in plan.reason and "workspace" in plan.reason


def test_a_warm_start_keeps_the_optimum():
    terrain = _moved(scenarios.obstacle(), 0.5, 0.2)
    planner = PosturePlanner()
    cold = planner.plan(terrain, 2)
    warm = planner.plan(terrain, 2, warm_start=cold)
    assert warm.cost == pytest.approx(cold.cost, rel=1e-4)


def _start_of(plan, j: int, shift=(0.0, 0.0, 0.0), tilt=(0.0, 0.0, 0.0)) -> StartPosture:
    """Round ``j`` of ``plan`` as a given start, its body moved by ``shift`` [m] and turned by
    ``tilt`` [rad]."""
    return StartPosture(plan.com[j] + shift, plan.rpy[j] + tilt, plan.toes[j], plan.regions[j])


def test_the_terrain_start_given_explicitly_is_the_same_problem():
    terrain, planner = scenarios.steps(), PosturePlanner()
    default = planner.plan(terrain, 6)
    given = planner.plan(terrain, 6, start=_start_of(default, 0))
    assert given.cost == pytest.approx(default.cost, rel=1e-6)
    assert given.regions == default.regions


def test_a_plan_from_a_given_start_meets_every_constraint_and_beats_the_rest_of_the_old_plan():
    """From round 2 of a plan, displaced and turned, the planner keeps every constraint; from
    round 2 as planned, the old plan's rounds 3.. are a plan of the problem: the optimum is no dearer."""
    terrain, planner = scenarios.steps(), PosturePlanner()
    plan = planner.plan(terrain, 6)
    start = _start_of(plan, 2, shift=(0.004, -0.01, -0.015), tilt=(0.02, -0.01, 0.03))
    moved = planner.plan(terrain, 4, start=start)
    _check_plan(terrain, moved, planner, start=start)
    aim = Terrain(terrain.name, terrain.regions, terrain.boxes, terrain.start_com, plan.com[-1], plan.rpy[-1])
    rest = planner.formulation(aim, 4, _start_of(plan, 2))
    again = planner.plan(aim, 4, start=_start_of(plan, 2))
    assert again.cost <= rest.cost_of(rest.vector_of(plan.com[2:], plan.rpy[2:], plan.toes[2:])) + 1e-6


def test_a_warm_start_gives_the_branch_and_bound_a_plan_before_its_search():
    """With no time to search, the warm start's regions are still a plan (one relaxation); a cold
    search has none."""
    terrain = scenarios.steps()
    plan = PosturePlanner().plan(terrain, 6)
    hurried = planner_with(time_limit=1e-9)
    start = _start_of(plan, 2, shift=(0.0, 0.005, -0.01))
    # rounds 2..6 of the plan seed the 4-round re-plan from (a displaced) round 2
    warm_start = dataclasses.replace(plan, com=plan.com[2:], rpy=plan.rpy[2:], toes=plan.toes[2:],
                                     regions=plan.regions[2:])
    warm = hurried.plan(terrain, 4, warm_start=warm_start, start=start)
    cold = hurried.plan(terrain, 4, start=start)
    assert warm.found and warm.status == Status.FEASIBLE and warm.regions[1:] == plan.regions[3:]
    _check_plan(terrain, warm, hurried, start=start)
    assert not cold.found and cold.status == Status.TIME_LIMIT


def test_a_start_on_a_region_of_the_other_wall_is_refused():
    terrain, planner = scenarios.parallel(climb=0.1), PosturePlanner()
    plan = planner.plan(terrain, 1)
    regions = ("right",) + plan.regions[0][1:]
    with pytest.raises(InvalidInputError, match="LF stands on 'right'"):
        planner.plan(terrain, 1, start=StartPosture(plan.com[0], plan.rpy[0], plan.toes[0], regions))
    with pytest.raises(InvalidInputError, match="toes"):
        StartPosture(plan.com[0], plan.rpy[0], plan.toes[0, :5], plan.regions[0])


def test_bad_input_raises_with_what_to_change():
    planner = PosturePlanner()
    terrain = scenarios.parallel()
    with pytest.raises(InvalidInputError, match="rounds"):
        planner.plan(terrain, 0)
    with pytest.raises(InvalidInputError, match="method"):
        PostureSettings(method="milp")
    with pytest.raises(InvalidInputError, match="solver"):
        PostureSettings(solver="cplex")
    with pytest.raises(InvalidInputError, match="Terrain"):
        planner.plan({"regions": []}, 3)
    with pytest.raises(InvalidInputError, match="rel_gap"):
        PostureSettings(rel_gap=-1.0)
    with pytest.raises(InvalidInputError, match="threads"):
        PostureSettings(threads=0)
    with pytest.raises(InvalidInputError, match="StepBounds.com"):
        StepBounds(com=[0.1, -0.1, 0.1])
    with pytest.raises(InvalidInputError, match="PostureSettings"):
        PosturePlanner(settings={"solver": "bnb"})
    with pytest.raises(InvalidInputError, match="right wall"):
        planner_with(method="nlp").plan(_moved(terrain, 0.5, 0.2), 1,
                                        assignment=[("left", "left", "left", "left", "right", "right")])


def test_settings_round_trip_through_their_dict():
    settings = PostureSettings(steps=StepBounds(com=[0.05, 0.1, 0.12]), interleaved=True, solver="bnb",
                               time_limit=5.0)
    again = PostureSettings.from_dict(settings.to_dict())
    assert again.to_dict() == settings.to_dict()
    with pytest.raises(InvalidInputError, match="unknown keys"):
        PostureSettings.from_dict({"solver": "bnb", "gap": 0.1})


def test_gurobi_is_never_picked_silently():
    try:
        import gurobipy  # noqa: F401
    except ImportError:
        with pytest.raises(SolverUnavailableError, match="scip"):
            planner_with(solver="gurobi").plan(_moved(scenarios.parallel(), 0.5, 0.2), 2)
        return
    pytest.skip("gurobipy is installed; the licence decides")


@pytest.mark.parametrize("name", ["obstacle", "steps"])
def test_the_branch_and_bound_reaches_the_scip_optimum(name):
    start_z, climb, rounds = {"obstacle": (0.6, 0.3, 3), "steps": (0.75, 0.25, 3)}[name]
    terrain = _moved(scenarios.by_name(name), start_z, climb)
    planner = PosturePlanner()
    scip = planner_with(solver="scip").plan(terrain, rounds)
    bnb = planner_with(solver="bnb").plan(terrain, rounds)
    assert bnb.status == Status.OPTIMAL and bnb.gap <= 1e-4 and bnb.n_binary == scip.n_binary
    _check_plan(terrain, bnb, planner)
    # on the steps the B&B's nodes carry the toes' transition flows: this checks them against SCIP
    assert (transition_flows(planner.formulation(terrain, rounds)) is not None) == (name == "steps")
    # both proven within 1e-4 of their own bound; SCIP's tolerances (1e-6 on the cones) allow it a
    # slightly different cost, so compare at a little more than the gap
    assert bnb.cost == pytest.approx(scip.cost, rel=2e-4)


def _suite_optima(names, scip_proves: bool) -> None:
    """The default B&B's plan meets every constraint and is proven optimal (rel_gap 1e-4). Where
    SCIP proves its own optimum too, both lie within 1e-4 above the true one, hence of each other
    (``scip_proves``); SCIP does not always: on steps-3 it reports a plan 3 % dearer than the B&B's
    as optimal (its warm start from the B&B's plan then finds that one), so on the whole suite the
    check is that the B&B's optimum is never worse than SCIP's."""
    for entry in terrain_suite(seed=0):
        if names is not None and entry.name not in names:
            continue
        default = PosturePlanner()
        bnb = default.plan(entry.terrain, entry.rounds)
        scip = planner_with(solver="scip", time_limit=600).plan(entry.terrain, entry.rounds)
        assert bnb.solver == "bnb" and bnb.status == Status.OPTIMAL, entry.name
        _check_plan(entry.terrain, bnb, default)
        if scip.found:   # within SCIP's time limit
            assert bnb.cost <= scip.cost * (1 + 1e-4), (entry.name, bnb.cost, scip.cost)
        if scip_proves:
            assert scip.status == Status.OPTIMAL, entry.name
            assert abs(bnb.cost - scip.cost) <= 1e-4 * scip.cost, (entry.name, bnb.cost, scip.cost)


def test_the_default_branch_and_bound_reaches_the_scip_optimum_on_a_sample_of_the_suite():
    _suite_optima({"gap-1", "angled-3", "band-5", "payload-2"}, scip_proves=True)


@pytest.mark.slow
def test_the_default_branch_and_bound_is_never_worse_than_scip_on_the_whole_suite():
    _suite_optima(None, scip_proves=False)


@pytest.mark.slow
def test_obstacle_twelve_rounds_bnb_matches_scip_and_turns_the_body():
    terrain = scenarios.obstacle()
    planner = PosturePlanner()
    scip = planner_with(solver="scip", time_limit=600).plan(terrain, scenarios.ROUNDS["obstacle"])
    bnb = planner_with(solver="bnb").plan(terrain, scenarios.ROUNDS["obstacle"])
    assert scip.status == bnb.status == Status.OPTIMAL
    _check_plan(terrain, bnb, planner)
    assert bnb.cost == pytest.approx(scip.cost, rel=1e-4)
    assert np.max(np.abs(bnb.rpy)) > np.deg2rad(2.0)
    used = {name for row in bnb.regions for name in row}
    assert {"left front", "right front", "left upper", "right upper"} <= used


def test_the_mirror_image_of_a_plan_is_a_plan_of_the_same_cost():
    """The fact behind the symmetry-breaking row sum_j pitch[j] >= 0 of mirror-symmetric terrains."""
    terrain = _moved(scenarios.obstacle(), 0.6, 0.3)
    planner = PosturePlanner()
    form = planner.formulation(terrain, 3)
    assert form.is_mirror_symmetric()
    plan = planner_with(solver="bnb").plan(terrain, 3)
    flip, swap = np.array([-1.0, 1.0, 1.0]), [3, 4, 5, 0, 1, 2]
    mirrored_com, mirrored_rpy = plan.com * flip, plan.rpy * np.array([1.0, -1.0, -1.0])
    mirrored_toes = plan.toes[:, swap] * flip
    assert form.cost_of(form.vector_of(plan.com, plan.rpy, plan.toes)) == pytest.approx(plan.cost, rel=1e-12)
    x = form.vector_of(mirrored_com, mirrored_rpy, mirrored_toes)
    assert form.cost_of(x) == pytest.approx(plan.cost, rel=1e-9)
    from dataclasses import replace

    names = tuple(tuple(row[k].replace("left", "L").replace("right", "left").replace("L", "right")
                        for k in swap) for row in plan.regions)
    mirror = replace(plan, com=mirrored_com, rpy=mirrored_rpy, toes=mirrored_toes, regions=names)
    _check_plan(terrain, mirror, planner)
    shifted = Terrain(terrain.name, terrain.regions, terrain.boxes, terrain.start_com + [0.01, 0, 0],
                      terrain.goal_com + [0.01, 0, 0])
    assert not planner.formulation(shifted, 3).is_mirror_symmetric()


def test_interleaved_gait_keeps_each_toe_in_reach_of_the_next_body_too():
    terrain = _moved(scenarios.parallel(), 0.5, 0.3)
    planner = planner_with(interleaved=True)
    plan = planner.plan(terrain, 3)
    _check_plan(terrain, plan, planner)
    params = planner.params
    for j in range(1, plan.rounds):
        hips = plan.com[j + 1] + params.workspace_centers() @ linearized_rotation(plan.rpy[j + 1]).T
        assert np.all(np.linalg.norm(plan.toes[j] - hips, axis=1) <= params.workspace_radius + TOL)
    assert plan.cost >= PosturePlanner().plan(terrain, 3).cost - 1e-9   # a tighter problem


@pytest.mark.parametrize("solver", ["bnb", "scip"])
def test_a_time_limit_returns_the_best_plan_so_far_or_says_none_was_found(solver):
    # the 12-round obstacle: ~1 s to proven optimality for the B&B, tens of seconds for SCIP
    terrain = scenarios.obstacle()
    plan = planner_with(solver=solver, time_limit=0.3).plan(terrain, scenarios.ROUNDS["obstacle"])
    assert plan.solve_time < 5.0
    if plan.found:
        assert plan.status == Status.FEASIBLE and plan.gap > 1e-4 and "gap" in plan.reason
    else:
        assert plan.status == Status.TIME_LIMIT and "time_limit" in plan.reason


def test_regions_whose_clearance_no_posture_within_the_bounds_meets_are_no_candidates():
    """Before any solve: no toe may stand on the obstacle's upper rectangle while the body cannot
    yet have risen above the obstacle, nor on the front column while it cannot yet be past the
    obstacle's front edge (the legs must stay on the region's side); later rounds keep them."""
    form = PosturePlanner().formulation(scenarios.obstacle(), scenarios.ROUNDS["obstacle"])
    (_, front), (_, top) = scenarios.OBSTACLE_Y, scenarios.OBSTACLE_Z
    body_high = [form.q0[:3]] + [form.ub[form.index(j, COM)] for j in range(1, form.rounds + 1)]
    for (j, leg), options in form.candidates.items():
        names = {form.regions[r].name.split()[-1] for r in options}
        highest = np.minimum(body_high[j - 1], body_high[j])   # the leg's rows hold at both bodies
        if highest[2] < top:
            assert "upper" not in names, (j, leg)
        if highest[1] < front:
            assert "front" not in names, (j, leg)
        if highest[2] > top + 0.3 and highest[1] > front + 0.3:
            assert {"front", "upper"} <= names, (j, leg, names)


def test_transition_flows_tighten_the_relaxation_on_steps_and_are_exact_at_a_plan():
    """The flows of each toe's regions over the rounds raise the bound of the B&B's root on the
    steps (the relaxed toes must pay the moves onto the step's face and off it), never above the
    optimum, and at a node that fixes every region the bound is the plan's own cost."""
    terrain, rounds = scenarios.steps(), 6
    planner = PosturePlanner()
    form = planner.formulation(terrain, rounds)
    flows = transition_flows(form)
    assert flows is not None and flows.legs == tuple(range(6))
    plan = planner.plan(terrain, rounds)
    assert plan.status == Status.OPTIMAL
    root = {key: frozenset(options) for key, options in form.candidates.items()}
    with_flows, without = NodeSolver(form).solve(root)[0], NodeSolver(form, transitions=False).solve(root)[0]
    assert without + 1e-3 * plan.cost < with_flows <= plan.cost * (1 + 1e-6)
    index = {region.name: k for k, region in enumerate(form.regions)}
    at_plan = {(j, leg): frozenset([index[plan.regions[j][leg]]]) for (j, leg) in form.candidates}
    bound, x, extra = NodeSolver(form).solve(at_plan)
    assert bound == pytest.approx(form.cost_of(x), rel=1e-6) and bound == pytest.approx(plan.cost, rel=1e-6)
    weights = flows.weights(extra, form.n)
    assert all(weights[(j, leg, r)] == pytest.approx(float(r == index[plan.regions[j][leg]]), abs=1e-6)
               for (j, leg, r) in weights)


def test_region_hulls_are_the_convex_hulls_of_the_regions(rng):
    """The B&B's node relaxation: a toe allowed several regions lies in the hull of their union."""
    from scipy.spatial import ConvexHull

    for terrain in (scenarios.obstacle(), scenarios.steps()):
        regions = terrain.regions_on("left")
        c, d, e, f = region_hull(list(regions))
        vertices = np.vstack([r.vertices for r in regions])
        assert np.all(vertices @ c.T - d <= 1e-9) and np.all(np.abs(vertices @ e.T - f) <= 1e-9)
        # every facet touches the union: nothing looser than the hull
        assert np.all(np.min(np.abs(vertices @ c.T - d), axis=0) <= 1e-9)
    points = rng.normal(size=(12, 3))
    a, b = hull_3d(points)
    hull = ConvexHull(points)
    probes = rng.normal(size=(500, 3)) * 1.5
    ours = np.all(probes @ a.T - b <= 1e-9, axis=1)
    scipys = np.all(probes @ hull.equations[:, :3].T + hull.equations[:, 3] <= 1e-9, axis=1)
    assert np.array_equal(ours, scipys)


def _leg_points(hexapod, leg: int, com, rotation, toe, samples: int = 8) -> np.ndarray:
    """Points along the femur and tibia axes of ``leg`` placed at ``toe`` by IK, world frame, (k, 3) [m]."""
    params = hexapod.params
    q = hexapod.inverse_kinematics(leg, rotation.T @ (toe - com))
    phi = params.mount_yaw[leg] + q[0]
    direction = np.array([np.cos(phi), np.sin(phi), 0.0])
    hip = params.hip_positions()[leg]
    femur_root = hip + params.coxa_length * direction
    knee = femur_root + params.femur_length * (np.cos(q[1]) * direction + [0.0, 0.0, np.sin(q[1])])
    s = np.linspace(0.0, 1.0, samples)[:, None]
    body_frame = np.vstack([hip + s * (femur_root - hip), femur_root + s * (knee - femur_root),
                            knee + s * (hexapod.forward_kinematics(leg, q) - knee)])
    return com + body_frame @ rotation.T


def test_the_obstacle_plan_keeps_every_leg_off_the_obstacle():
    """Through the whole gait (each toe's swing along the straight line between its footholds with
    the body at the step's pose, then the body's pushes), the femur and tibia axes stay at least a
    link radius outside the obstacle, and the body's centre plane outside it by half its thickness."""
    from planner import gait_instants

    terrain = scenarios.obstacle()
    plan = planner_with(solver="bnb").plan(terrain, scenarios.ROUNDS["obstacle"])
    assert plan.found and plan.com[-1, 2] > 1.25   # over the obstacle's top (1.2 m)
    hexapod = Hexapod()
    params = hexapod.params
    box = next(b for b in terrain.boxes if b.name == "obstacle")
    low, high = box.center - box.half_extents, box.center + box.half_extents

    def outside(points, margin):
        inside = np.all((points > low - margin) & (points < high + margin), axis=1)
        return not np.any(inside)

    # the swings: round j's toes placed one by one with the body at pose j-1
    for j in range(1, plan.rounds + 1):
        rotation = rotation_matrix(plan.rpy[j - 1])
        for leg in range(6):
            for s in np.linspace(0.0, 1.0, 9):
                toe = plan.toes[j - 1, leg] + s * (plan.toes[j, leg] - plan.toes[j - 1, leg])
                points = _leg_points(hexapod, leg, plan.com[j - 1], rotation, toe)
                assert outside(points, params.link_radius), (j, leg, s)
    # the pushes: every instant of the gait (the body at its pushed poses, every leg on its toe)
    for instant in gait_instants(plan.com, plan.rpy, plan.toes, plan.regions):
        rotation = rotation_matrix(instant.rpy)
        for leg in range(6):
            assert outside(_leg_points(hexapod, leg, instant.com, rotation, instant.toes[leg]),
                           params.link_radius), (instant.label, leg)
        angles = np.linspace(0, 2 * np.pi, 24)
        rim = params.hip_radius * np.stack([np.cos(angles), np.sin(angles), np.zeros(24)], axis=1)
        assert outside(instant.com + rim @ rotation.T, params.body_thickness / 2), instant.label


@pytest.mark.parametrize("name", ["band-5", "steps-1"])
def test_helper_threads_give_the_same_plan_bit_for_bit(name, monkeypatch):
    """The look-aheads only solve ahead of the search: the same nodes, plan and proof, and some of
    the search's relaxations were a helper's (on steps-1 with the transition flows)."""
    entry = next(entry for entry in terrain_suite(seed=0) if entry.name == name)
    terrain, rounds = entry.terrain, entry.rounds
    taken = []
    take = bnb.Lookahead.take

    def counting_take(self, counter, allowed):
        taken.append(counter in self.pending)
        return take(self, counter, allowed)
    monkeypatch.setattr(bnb.Lookahead, "take", counting_take)
    monkeypatch.setattr(bnb.Lookahead, "START_AFTER", 0)   # helpers from the root on: all of it ahead
    alone = planner_with(threads=1).plan(terrain, rounds)
    assert not any(taken)
    helped = planner_with(threads=3).plan(terrain, rounds)
    assert any(taken) and helped.status == alone.status == Status.OPTIMAL
    assert helped.nodes == alone.nodes > 1 and helped.regions == alone.regions and helped.cost == alone.cost
    for field in ("com", "rpy", "toes"):
        np.testing.assert_array_equal(getattr(helped, field), getattr(alone, field))


def test_the_search_size_is_reported():
    suite = {entry.name: entry for entry in terrain_suite(seed=0)}
    flat = suite["gap-1"]   # one region per wall: the root relaxation is the plan
    plan = planner_with(solver="bnb").plan(flat.terrain, flat.rounds)
    assert plan.status == Status.OPTIMAL and plan.n_binary == 0 and plan.nodes == 1
    banded = suite["band-5"]
    for solver in ("bnb", "scip"):
        plan = planner_with(solver=solver).plan(banded.terrain, banded.rounds)
        assert plan.status == Status.OPTIMAL and plan.nodes > 1, solver  # a region to choose: a search
