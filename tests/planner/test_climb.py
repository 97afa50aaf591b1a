import numpy as np
import pytest

from planner import (
    ClimbPlan,
    ForceSettings,
    Hexapod,
    InvalidInputError,
    PostureSettings,
    StartPosture,
    Status,
    gait_instants,
    plan_climb,
    replan_forces,
    replan_remaining,
    rotation_matrix,
    scenarios,
)

QUICK = PostureSettings(time_limit=30)


@pytest.fixture(scope="module")
def short_plan() -> ClimbPlan:
    return plan_climb(scenarios.parallel(climb=0.1), 1, posture=QUICK)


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
        assert short_plan.s_mu[k] >= short_plan.force_settings.s_mu * (1 - 1e-6)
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
    statistics = short_plan.statistics
    assert statistics.force_variables == 12 * 19 - 6 * 3  # 6 instants with 6 legs, 6 with 5
    # rows of the problems built: 6 + 10 n + 1 per instant with n legs in stance
    assert statistics.force_constraints == 6 * (6 + 10 * 6 + 1) + 6 * (6 + 10 * 5 + 1)
    assert statistics.posture_time > 0 and statistics.n_instants == 12


def test_low_friction_is_a_force_failure_with_the_instant_named():
    plan = plan_climb(scenarios.parallel(climb=0.1, mu=0.15), 1, posture=QUICK)
    assert plan.status == Status.FORCE_FAILURE
    assert "round 1" in plan.reason
    assert not plan.found


def test_unreachable_goal_is_a_kinematic_failure():
    plan = plan_climb(scenarios.parallel(climb=2.0), 1, posture=QUICK)
    assert plan.status == Status.KINEMATIC_FAILURE and "rounds" in plan.reason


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
    assert replan_forces(short_plan, short_plan.terrain.with_mu(0.15)).status == Status.FORCE_FAILURE


def test_the_settings_travel_with_the_plan_and_replanning_solves_the_same_problem(tmp_path):
    force = ForceSettings(s_mu=2.0, normal_weight=0.05, regularization=1e-2, max_normal_force=150.0)
    posture = PostureSettings(time_limit=30, solver="bnb")
    plan = plan_climb(scenarios.parallel(climb=0.1), 1, posture=posture, force=force, payload=1.5)
    path = tmp_path / "plan.json"
    plan.save(path)
    loaded = ClimbPlan.load(path)
    assert loaded.force_settings == force and loaded.payload == 1.5
    assert loaded.posture_settings.to_dict() == posture.to_dict()
    again = replan_forces(loaded)
    np.testing.assert_allclose(again.forces, plan.forces, atol=1e-9)
    assert np.all(again.forces @ [1.0, 0.0, 0.0] <= 150.0 + 1e-6)   # the force box is kept
    assert (again.s_mu[again.instant_found] >= 2.0 * (1 - 1e-6)).all()


def test_a_plan_saved_in_the_first_format_loads_with_its_settings(short_plan):
    data = short_plan.to_dict()
    data.pop("format")
    data.pop("posture_settings")
    force = data.pop("force_settings")
    data["interleaved"], data["s_mu_target"] = False, force["s_mu"]
    data["stats"] = dict(data.pop("statistics"), normal_weight=force["normal_weight"],
                         min_s_tau=force["min_s_tau"], payload=data.pop("payload"))
    old = ClimbPlan.from_dict(data)
    assert old.force_settings == short_plan.force_settings and old.payload == short_plan.payload
    assert old.statistics == short_plan.statistics and old.status == short_plan.status
    np.testing.assert_array_equal(old.forces, short_plan.forces)


def test_the_first_rounds_of_a_plan_are_a_plan():
    plan = plan_climb(scenarios.parallel(climb=0.2), 2, posture=QUICK)
    first = plan.first_rounds(1)
    assert first.rounds == 1 and first.n_instants == 12
    np.testing.assert_array_equal(first.forces, plan.forces[:12])
    assert first.regions == plan.regions[:2]
    with pytest.raises(InvalidInputError, match="rounds"):
        plan.first_rounds(3)


def test_a_replan_from_where_the_plan_stands_keeps_the_executed_rounds_and_the_schedule():
    """Re-planning rounds 3..5 of a 5-round climb from its own round-2 posture, moved 1 cm: the
    first two rounds' instants are the plan's, the schedule has the same instants, the new rounds
    start at the given posture and every instant has safe forces."""
    plan = plan_climb(scenarios.parallel(climb=0.4), 5)
    start = StartPosture(plan.com[2] + [0.0, 0.01, -0.01], plan.rpy[2], plan.toes[2], plan.regions[2])
    result = replan_remaining(plan, 2, start)
    assert result.found and result.rounds == 3, result.reason
    new = result.plan
    assert new.found and new.rounds == plan.rounds and new.n_instants == plan.n_instants
    assert new.instant_kind == plan.instant_kind and np.array_equal(new.instant_leg, plan.instant_leg)
    assert np.array_equal(new.instant_round, plan.instant_round)
    executed = plan.instant_round <= 2
    assert np.array_equal(new.instant_com[executed], plan.instant_com[executed])
    assert np.allclose(new.com[2], start.com) and np.allclose(new.toes[2], start.toes)
    assert np.all(new.s_mu[~executed] >= new.force_settings.s_mu - 1e-6)
    # The last posture aims where the old plan ends.
    assert np.linalg.norm(new.com[-1] - plan.com[-1]) < 0.02


def test_a_replan_that_finds_nothing_says_why():
    plan = plan_climb(scenarios.parallel(climb=0.3), 3)
    far = StartPosture(plan.com[1] + [0.0, 0.0, 0.0], plan.rpy[1], plan.toes[1], plan.regions[1])
    walls = scenarios.parallel(gap=2.0)   # the walls moved out of reach
    result = replan_remaining(plan, 1, far, terrain=walls)
    assert not result.found and result.plan is None
    assert result.status in (Status.INFEASIBLE, Status.NO_CONTACT) and "posture planner" in result.reason
    with pytest.raises(InvalidInputError, match="done"):
        replan_remaining(plan, 3, far)
