"""The margin study on a one-round climb: every feasible plan is climbed, the plan at mu_min is
tried on slipperier walls, and the report (table, heat map, JSON) says so."""

import math

from climb_env.studies.margin import MarginStudy, margin_study
from planner import SuiteTerrain, scenarios


def test_the_margin_study_climbs_every_feasible_plan_and_probes_below_mu_min(tmp_path):
    entry = SuiteTerrain("short", "parallel", scenarios.parallel(climb=0.1), rounds=1)
    study = margin_study([entry], mus=(0.3, 0.5, 1.0), processes=1, plan_dir=tmp_path / "plans",
                         climb_dir=tmp_path / "climbs", progress=False)
    by_mu = {p.mu: p for p in study.points}
    assert by_mu[1.0].feasible and by_mu[1.0].outcome == "climbs"
    assert by_mu[0.5].feasible and by_mu[0.5].outcome == "climbs" and by_mu[0.5].min_s_mu >= 1.3
    # 0.3 is below the plan's mu_min: the plan made at 0.5 on walls of 0.3
    assert not by_mu[0.3].feasible and by_mu[0.3].planned_mu == 0.5 and by_mu[0.3].outcome != "not simulated"
    (row,) = study.summary()
    assert row["planner_mu_min"] == 0.5 and row["climbed"] == row["feasible"] == 2
    assert row["simulated_mu_min"] <= row["planner_mu_min"]
    assert "short" in study.table() and "climbed 2 of 2 feasible plans" in study.table()
    study.save(tmp_path / "margin.json")
    again = MarginStudy.load(tmp_path / "margin.json")
    assert [p.outcome for p in again.points] == [p.outcome for p in study.points]
    assert study.plot(tmp_path / "margin.png").stat().st_size > 1000
    assert list((tmp_path / "plans").glob("short-*.json"))   # the postures are cached
    assert all(math.isfinite(p.seconds) for p in study.points)
    # a study cut off resumes: the same study again reads every climb back (its wall time too)
    again = margin_study([entry], mus=(0.3, 0.5, 1.0), processes=1, plan_dir=tmp_path / "plans",
                         climb_dir=tmp_path / "climbs", progress=False)
    assert again.points == study.points
    assert len(list((tmp_path / "climbs").glob("short-*.json"))) == len(study.points)


def test_the_margin_command_has_help(capsys):
    import pytest

    from climb_env.__main__ import main

    with pytest.raises(SystemExit):
        main(["margin", "--help"])
    assert "--set KEY=VALUE" in capsys.readouterr().out


def test_the_margin_study_is_the_same_on_ray(tmp_path, local_ray):
    from planner import Backend

    entry = SuiteTerrain("short", "parallel", scenarios.parallel(climb=0.1), rounds=1)
    runs = [margin_study([entry], mus=(1.0,), plan_dir=tmp_path / "plans", progress=False, backend=backend)
            for backend in (Backend(processes=1), Backend("ray"))]
    here, on_ray = ([(p.mu, p.outcome, p.min_s_mu, p.max_slip, p.steps) for p in r.points] for r in runs)
    assert here == on_ray and here[0][1] == "climbs"
