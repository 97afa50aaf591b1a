"""The planner's feasibility labels against what the simulated expert does on the same walls."""

import pytest

from climb_env.studies import expert_climb
from planner import plan_climb, replan_forces, scenarios


def test_a_feasible_point_climbs_and_a_force_failure_slips_in_simulation():
    plan = plan_climb(scenarios.angled(5.0, climb=0.2, mu=1.2), 2)
    assert plan.found, plan.reason
    assert expert_climb(plan, 1.2).outcome == "climbs"
    low = replan_forces(plan, plan.terrain.with_mu(0.3))
    assert low.status == "force_failure"
    climb = expert_climb(plan, 0.3)  # the same postures on walls the planner rejects
    assert climb.outcome in ("slips", "falls"), climb.reason


@pytest.mark.parametrize("alpha", [10.0, 20.0])
def test_the_expert_climbs_angled_walls_with_a_short_plan(alpha):
    # The six-leg stances after a round's last step ask for normals beyond the action's 160 N; a
    # clipped set is not balanced on angled walls (the normals' y components no longer cancel the
    # friction), so the body drifted along y and the toes slid at the first push.
    plan = plan_climb(scenarios.angled(alpha, climb=0.2, mu=1.2), 2)
    assert plan.found, plan.reason
    climb = expert_climb(plan, 1.2)
    assert climb.outcome == "climbs", climb.reason


def test_validate_feasibility_command_prints_the_agreement(capsys, tmp_path):
    from climb_env.__main__ import main
    from planner import feasibility_grid

    grid = feasibility_grid([0.0], [0.3, 1.0], rounds=1, climb=0.1, processes=1, progress=False)
    grid.save(tmp_path / "grid.json")
    assert main(["validate-feasibility", "--grid", str(tmp_path / "grid.json"), "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "2 of 2 simulated points agree" in out
