import numpy as np
import pytest

from planner import InvalidInputError, scenarios
from planner.climb import ClimbPlan, plan_climb, replan_forces
from planner.gait import gait_instants
from planner.robot import Hexapod, rotation_matrix


@pytest.fixture(scope="module")
def short_plan() -> ClimbPlan:
    return plan_climb(scenarios.parallel(climb=0.1), 1, time_limit=30)


def test_gait_has_twelve_instants_per_round_six_lifted(short_plan):
    assert short_plan.n_instants == 12 * short_plan.rounds
    kinds = np.array(short_plan.instant_kind)
    assert (kinds == "lift").sum() == 6 * short_plan.rounds
    lifted = short_plan.in_stance[kinds == "lift"]
    assert np.all(lifted.sum(axis=1) == 5)
    assert np.all(short_plan.in_stance[kinds == "push"])
    # Each leg is lifted exactly once per round.
    for j in range(1, short_plan.rounds + 1):
        legs = short_plan.instant_leg[(kinds == "lift") & (short_plan.instant_round == j)]
        assert sorted(legs) == list(range(6))


def test_interleaved_gait_pushes_after_every_step(short_plan):
    p = short_plan
    instants = gait_instants(p.com, p.rpy, p.toes, p.regions, interleaved=True)
    assert [i.kind for i in instants[:4]] == ["lift", "push", "lift", "push"]
    np.testing.assert_allclose(instants[-1].com, p.com[-1])
    np.testing.assert_allclose(instants[-1].toes, p.toes[-1])


def test_every_instant_has_ik_consistent_joint_angles_and_balanced_forces(short_plan):
    hexapod = Hexapod(short_plan.params)
    weight = short_plan.params.weight
    assert short_plan.found, short_plan.reason
    for k in range(short_plan.n_instants):
        for leg in range(6):
            toe = hexapod.forward_kinematics(leg, short_plan.joint_angles[k, leg],
                                             rotation_body_to_world=rotation_matrix(short_plan.instant_rpy[k]))
            np.testing.assert_allclose(toe + short_plan.instant_com[k], short_plan.instant_toes[k, leg],
                                       atol=1e-9)
        np.testing.assert_allclose(short_plan.forces[k].sum(axis=0), [0, 0, weight], atol=1e-5 * weight)
        assert short_plan.s_mu[k] >= short_plan.s_mu_target * (1 - 1e-6)
        assert short_plan.s_tau[k] >= 1 - 1e-6


def test_saved_plan_loads_back_equal(short_plan, tmp_path):
    path = tmp_path / "plan.json"
    short_plan.save(path)
    loaded = ClimbPlan.load(path)
    assert loaded == short_plan
    np.testing.assert_array_equal(loaded.forces, short_plan.forces)
    assert loaded.terrain.to_dict() == short_plan.terrain.to_dict()


def test_statistics_table_reports_both_parts(short_plan):
    table = short_plan.statistics_table()
    assert "Posture planner" in table and "Force planner" in table and "Total" in table
    assert short_plan.stats["force_variables"] == 12 * 19 - 6 * 3  # 6 instants with 6 legs, 6 with 5
    assert short_plan.stats["posture_time"] > 0


def test_low_friction_is_a_force_failure_with_the_instant_named():
    plan = plan_climb(scenarios.parallel(climb=0.1, mu=0.15), 1, time_limit=30)
    assert plan.status == "force_failure"
    assert "round 1" in plan.reason
    assert not plan.found


def test_unreachable_goal_is_a_kinematic_failure():
    plan = plan_climb(scenarios.parallel(climb=2.0), 1, time_limit=30)
    assert plan.status == "kinematic_failure" and "rounds" in plan.reason


def test_bad_terrain_raises():
    with pytest.raises(InvalidInputError):
        plan_climb("parallel", 1)


def test_replanning_forces_on_the_same_postures_gives_the_same_plan(short_plan):
    again = replan_forces(short_plan)
    np.testing.assert_allclose(again.forces, short_plan.forces, atol=1e-9)
    assert again.status == short_plan.status


def test_higher_friction_keeps_a_feasible_plan_feasible(short_plan):
    for mu in (1.2, 2.0):
        assert replan_forces(short_plan, short_plan.terrain.with_mu(mu)).found
    assert replan_forces(short_plan, short_plan.terrain.with_mu(0.15)).status == "force_failure"
