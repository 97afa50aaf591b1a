"""The shipped plans still match the planner: same terrain, and the force stage reproduces them."""

import numpy as np
import pytest

from climb_env.plan_store import plan_path, shipped_plan
from planner import (
    ClimbPlan,
    ForcePlanner,
    Hexapod,
    HexapodParams,
    PosturePlanner,
    gait_instants,
    rounds_to_goal,
    scenarios,
)


@pytest.mark.parametrize("name", sorted(scenarios.BUILT_IN))
def test_shipped_plan_is_of_the_built_in_terrain_and_robot(name):
    plan = ClimbPlan.load(plan_path(name))
    assert plan.found, plan.reason
    assert plan.terrain.to_dict() == scenarios.by_name(name).to_dict()
    assert plan.params == HexapodParams()
    assert plan.rounds == scenarios.ROUNDS[name]
    np.testing.assert_allclose(plan.com[0], plan.terrain.start_com, atol=1e-6)
    # The goal is a cost of the posture planner, not a constraint: the plan climbs most of the way.
    climb = plan.terrain.goal_com[2] - plan.terrain.start_com[2]
    assert plan.com[-1, 2] - plan.com[0, 2] > 0.8 * climb


@pytest.mark.parametrize("name", sorted(scenarios.BUILT_IN))
def test_force_stage_reproduces_the_shipped_plan(name):
    """The gait instants of the stored postures, and the force planner at each of them, give the
    stored instants, joint angles and forces back (a planner change that alters them fails here:
    run ``python -m climb_env make-plans``)."""
    plan = shipped_plan(name)
    hexapod = Hexapod(plan.params)
    instants = gait_instants(plan.com, plan.rpy, plan.toes, plan.regions, plan.posture_settings.interleaved)
    assert [i.kind for i in instants] == list(plan.instant_kind)
    planner = ForcePlanner(hexapod, plan.force_settings)
    weight = plan.params.weight
    for k, instant in enumerate(instants):
        np.testing.assert_allclose(instant.toes, plan.instant_toes[k], atol=1e-12)
        stance = instant.stance(hexapod, plan.terrain)
        np.testing.assert_allclose(stance.joint_angles, plan.joint_angles[k], atol=1e-9)
        result = planner.solve(stance)
        assert result.found, f"instant {k}: {result.reason}"
        np.testing.assert_allclose(result.forces, plan.forces[k], atol=1e-4 * weight)
        np.testing.assert_allclose(result.joint_targets, plan.joint_targets[k], atol=1e-5)


@pytest.mark.parametrize("name", [
    "parallel", "angled",  # about a second each with SCIP; steps and obstacle take 7-18 s
    pytest.param("steps", marks=pytest.mark.slow), pytest.param("obstacle", marks=pytest.mark.slow)])
def test_the_posture_planner_still_makes_the_shipped_postures(name):
    """Planning the scenario again gives the shipped postures (the force-stage test above cannot
    see a posture-planner change: the shipped plans were once stale by 3 mm on steps and 17 cm on
    obstacle). Fails after a planner change: run ``python -m climb_env make-plans``."""
    shipped = shipped_plan(name)  # re-planned with the settings it keeps (its solver among them)
    again = PosturePlanner(shipped.params, shipped.posture_settings).plan(scenarios.by_name(name),
                                                                          scenarios.ROUNDS[name])
    assert again.regions == shipped.regions
    np.testing.assert_allclose(again.com, shipped.com, atol=1e-4)
    np.testing.assert_allclose(again.toes, shipped.toes, atol=1e-4)
    np.testing.assert_allclose(again.rpy, shipped.rpy, atol=1e-4)


def test_default_rounds_cover_the_climb_at_the_step_bounds():
    assert rounds_to_goal(scenarios.steps()) == 6  # 0.6 m at 0.1 m per round
    assert rounds_to_goal(scenarios.parallel(climb=0.1)) == 1
    # the built-ins' rounds are these, except where the obstacle's detour needs more
    for name, rounds in scenarios.ROUNDS.items():
        expected = rounds_to_goal(scenarios.by_name(name))
        assert rounds == expected if name != "obstacle" else rounds > expected


def test_unknown_scenario_is_refused():
    with pytest.raises(ValueError, match="unknown scenario"):
        shipped_plan("ladder")
