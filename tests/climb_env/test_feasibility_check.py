"""The planner's feasibility labels against what the simulated expert does on the same walls."""

import pytest

from climb_env.feasibility_check import run_expert
from planner import scenarios
from planner.climb import plan_climb, replan_forces


def test_a_feasible_point_climbs_and_a_force_failure_slips_in_simulation():
    plan = plan_climb(scenarios.angled(5.0, climb=0.2, mu=1.2), 2)
    assert plan.found, plan.reason
    assert run_expert(plan, 1.2)[0] == "climbs"
    low = replan_forces(plan, plan.terrain.with_mu(0.3))
    assert low.status == "force_failure"
    outcome, reason = run_expert(plan, 0.3)  # the same postures on walls the planner rejects
    assert outcome in ("slips", "falls"), reason


@pytest.mark.parametrize("alpha", [10.0, 20.0])
def test_the_expert_climbs_angled_walls_with_a_short_plan(alpha):
    # The six-leg stances after a round's last step ask for normals beyond the action's 160 N; a
    # clipped set is not balanced on angled walls (the normals' y components no longer cancel the
    # friction), so the body drifted along y and the toes slid at the first push.
    plan = plan_climb(scenarios.angled(alpha, climb=0.2, mu=1.2), 2)
    assert plan.found, plan.reason
    outcome, reason = run_expert(plan, 1.2)
    assert outcome == "climbs", reason
