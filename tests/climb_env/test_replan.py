"""Facts about online re-planning (``replan="round"``): the remaining rounds are planned again at
every round boundary from the measured state, and the expert recovers where a fixed plan cannot."""

import numpy as np
import pytest

from climb_env import TwoWallClimbEnv, shipped_plan
from planner import scenarios

PROVEN = 30.0
"""A re-plan time limit the search never reaches here: each re-plan is proven optimal, so the
episode does not depend on how fast the machine is (the default 50 ms stops on the clock)."""


def _climb(env: TwoWallClimbEnv, disturb=None) -> tuple[dict, list[tuple[int, dict]]]:
    """The expert's episode; ``disturb(env, step)`` runs before each step. Returns the last info
    and the (step, info["replan"]) of every step that re-planned."""
    env.reset(seed=0)
    replans, step = [], 0
    while True:
        if disturb is not None:
            disturb(env, step)
        _, _, terminated, truncated, info = env.step(env.expert_action())
        if "replan" in info:
            replans.append((step, info["replan"]))
        step += 1
        if terminated or truncated:
            return info, replans


def test_replanning_reports_each_round_boundary_and_the_expert_still_climbs():
    plan = shipped_plan("parallel").first_rounds(3)
    env = TwoWallClimbEnv(plan=plan, replan="round", replan_time_limit=PROVEN)
    info, replans = _climb(env)
    assert info["is_success"], info.get("termination_reason")
    starts = [env.controller.instant_start(k) for k in range(1, plan.n_instants)
              if plan.instant_round[k] != plan.instant_round[k - 1]]
    # reported by the step that ends a round, before the next round's first action is chosen
    assert [step + 1 for step, _ in replans] == starts and len(starts) == 2
    for _, record in replans:
        assert record["switched"] and record["status"] == "optimal"
        assert 0 < record["posture_time"] <= record["time"] and record["nodes"] >= 1
    assert env.replans == [record for _, record in replans]
    assert env.current_plan is not env.plan and env.current_plan.rounds == plan.rounds
    env.close()
    fixed = TwoWallClimbEnv(plan=plan)
    info, replans = _climb(fixed)
    assert info["is_success"] and not replans and fixed.current_plan is fixed.plan
    fixed.close()


@pytest.mark.parametrize("bottom", [0.80, pytest.param(0.70, marks=pytest.mark.slow)])
def test_when_the_step_moves_the_replanning_expert_climbs_and_the_fixed_one_does_not(bottom):
    """The step moves 5 cm (up, or down) while the robot climbs the wall below it: the fixed plan
    puts toes where the step was and slides off; the re-planning expert plans on the moved step."""
    moved = scenarios.steps(bottom=bottom)

    def move_the_step(env, step):
        if step == 400:   # round 2 of 6; the toes reach the step in round 4
            env.set_walls(moved)

    outcomes = {}
    for replan in ("round", None):
        env = TwoWallClimbEnv("steps", replan=replan, replan_time_limit=PROVEN)
        info, replans = _climb(env, move_the_step)
        outcomes[replan] = info
        if replan:
            assert len(replans) == 5 and all(record["switched"] for _, record in replans)
            assert any(name == "left step" for name in env.current_plan.regions[4])
        env.close()
    assert outcomes["round"]["is_success"], outcomes["round"].get("termination_reason")
    assert not outcomes[None]["is_success"]
    assert outcomes[None]["termination_reason"].startswith(("slip", "fall"))


def test_a_failed_replan_keeps_the_current_plan_and_says_why():
    """Walls moved out of reach at a round boundary: no postures; the plan is kept, the reason is
    in info, and the episode ends with its reason rather than an exception."""
    plan = shipped_plan("parallel").first_rounds(2)
    env = TwoWallClimbEnv(plan=plan, replan="round")
    boundary = next(env.controller.instant_start(k) for k in range(1, plan.n_instants)
                    if plan.instant_round[k] == 2)

    def move_the_walls_away(env, step):
        if step == boundary - 1:   # the last step of round 1, which re-plans at its end
            env.set_walls(scenarios.parallel(gap=2.0))

    info, replans = _climb(env, move_the_walls_away)
    (step, record), = replans
    assert step == boundary - 1 and not record["switched"]
    assert record["reason"].startswith("the current plan is kept: posture planner")
    assert env.current_plan is env.plan
    assert not info["is_success"] and info["termination_reason"]
    env.close()


@pytest.mark.parametrize("scenario, force, early", [
    ("parallel", (0.0, 0.0, -150.0), 2),
    pytest.param("angled", (0.0, 100.0, 0.0), 0, marks=pytest.mark.slow)])
def test_after_a_push_that_ends_at_a_round_boundary_the_replanning_expert_climbs_and_the_fixed_one_does_not(
        scenario, force, early):
    """A push of 0.2 s that ends ``early`` steps before round 2 starts (150 N down on the parallel
    walls, 100 N along the angled ones): the fixed plan lifts the next leg while the body is still
    being pulled back to its plan and a toe slides; the re-planning expert plans round 2 from where
    the push left the body and climbs. (Of 162 such pushes, 0-4 steps before rounds 2-4 on three
    scenarios, re-planning alone climbed 29, the fixed plan alone none: README.)"""
    plan = shipped_plan(scenario).first_rounds(2)
    probe = TwoWallClimbEnv(plan=plan)
    boundary = next(probe.controller.instant_start(k) for k in range(1, plan.n_instants)
                    if plan.instant_round[k] == 2)
    probe.close()

    def push(env, step):
        if step == boundary - 6 - early:   # 6 steps of push
            env.push_body(np.array(force), 0.2)

    outcomes = {}
    for replan in ("round", None):
        env = TwoWallClimbEnv(plan=plan, replan=replan, replan_time_limit=PROVEN)
        info, replans = _climb(env, push)
        outcomes[replan] = info, replans
        env.close()
    (info, replans), (fixed, _) = outcomes["round"], outcomes[None]
    assert info["is_success"], info.get("termination_reason")
    assert replans and replans[0][0] == boundary - 1 and replans[0][1]["switched"]
    assert not fixed["is_success"]
    assert fixed["termination_reason"].startswith(("slip", "fall"))


def test_a_push_moves_the_body_along_it_and_the_walls_push_back():
    """A push F on the braced body (0.2 s, six toes down): the body gives way along F (the legs are
    springs), and the walls' forces on the toes change against F."""
    push = np.array([0.0, 25.0, -10.0])
    runs = []
    for force in (np.zeros(3), push):
        env = TwoWallClimbEnv("parallel")
        env.reset(seed=0)
        env.push_body(force, 2.0)
        walls, body = [], []
        for _ in range(6):   # the first leg is still unloading: every toe holds
            env.step(env.expert_action())
            walls.append(env.measured_contact_forces().sum(axis=0))
            body.append(env.measured_stance().com)
        runs.append((np.array(walls), np.array(body)))
        env.close()
    along = push / np.linalg.norm(push)
    moved = (runs[1][1][-1] - runs[0][1][-1]) @ along
    pushed_back = (runs[1][0] - runs[0][0]).mean(axis=0) @ along
    assert moved > 5e-3, f"the body moved {moved * 1e3:.1f} mm along the push"
    assert pushed_back < -0.5 * np.linalg.norm(push), f"the walls changed by {pushed_back:.1f} N along it"


def test_bad_replan_settings_are_refused():
    with pytest.raises(ValueError, match="replan"):
        TwoWallClimbEnv("parallel", replan="always")
    with pytest.raises(ValueError, match="replan_time_limit"):
        TwoWallClimbEnv("parallel", replan="round", replan_time_limit=0.0)
    env = TwoWallClimbEnv("parallel")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="force"):
        env.push_body([0.0, np.nan, 0.0], 0.1)
    env.close()
