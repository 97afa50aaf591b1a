"""The planner's feasibility labels against what the simulated expert does on the same walls."""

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
