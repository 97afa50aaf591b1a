"""The generated QOCO solver (planner.generated) and the projection solved with it."""

import clarabel
import numpy as np
import pytest

from planner import ForcePlanner, ForceProjector, Hexapod, nominal_stance
from planner.conic import ClarabelProblem
from planner.errors import SolverUnavailableError
from planner.generated import GeneratedProblem, compiler

pytest.importorskip("qocogen")
needs_compiler = pytest.mark.skipif(compiler() is None, reason="no C compiler to build the generated solver")


@needs_compiler
def test_a_generated_solver_finds_clarabels_optimum_on_its_pattern(rng):
    """min ||x - t||^2 over {sum x = 1, x >= 0, ||(x1, x2)|| <= x0} for random t: the generated
    solver's optimum is Clarabel's (both to their tolerances) and lies in the set."""
    pattern = np.vstack([np.ones((1, 3), bool), np.eye(3, dtype=bool), np.eye(3, dtype=bool)])
    a = np.vstack([np.ones((1, 3)), -np.eye(3), -np.eye(3)])
    b = np.array([1.0, 0, 0, 0, 0, 0, 0])
    generated = GeneratedProblem(pattern, 1, 3, np.full(3, 2.0))
    reference = ClarabelProblem(pattern, [clarabel.ZeroConeT(1), clarabel.NonnegativeConeT(3),
                                          clarabel.SecondOrderConeT(3)], np.full(3, 2.0))
    for _ in range(10):
        target = rng.normal(size=3)
        solution, expected = generated.solve(a, b, -2 * target), reference.solve(a, b, -2 * target)
        assert solution.solved and expected.solved
        np.testing.assert_allclose(solution.x, expected.x, atol=1e-5)
        x = solution.x
        assert abs(x.sum() - 1) < 1e-6 and x.min() >= -1e-7 and np.hypot(x[1], x[2]) <= x[0] + 1e-6
        assert solution.objective == pytest.approx(x @ x - 2 * target @ x, abs=1e-6)


@needs_compiler
@pytest.mark.parametrize("lifted", [None, 2])
def test_the_generated_projection_is_clarabels_where_the_torque_bound_and_the_box_bind(rng, lifted):
    """ForceProjector(solver="generated") solves the whole projection in C: on proposals that make
    the torque bound or the force box bind (a 60 N box, a torque limit within reach at S_tau = 2.5),
    with six and with five stance legs, its forces are Clarabel's and every bound holds."""
    hexapod = Hexapod()
    mask = np.ones(6, bool)
    if lifted is not None:
        mask[lifted] = False
    stance = nominal_stance(hexapod, in_stance=mask)
    generated, plain = ForceProjector(hexapod, "generated"), ForceProjector(hexapod)
    weight, active = hexapod.params.weight, 0
    for _ in range(12):
        proposed = rng.normal(scale=60.0, size=(6, 3))
        result = generated.project(stance, proposed, 1.8, 2.5, 2.0, max_normal_force=60.0)
        expected = plain.project(stance, proposed, 1.8, 2.5, 2.0, max_normal_force=60.0)
        assert generated.solver == "generated" and result.feasible == expected.feasible
        np.testing.assert_allclose(result.forces, expected.forces, atol=1e-4 * weight)
        if result.feasible:
            assert result.s_mu >= 1.8 * (1 - 1e-6) and result.s_tau >= 2.5 * (1 - 1e-6)
            normal = np.einsum("ij,ij->i", result.forces, stance.normals)[stance.legs]
            assert normal.max() <= 60.0 * (1 + 1e-6) and normal.min() >= 2.0 * (1 - 1e-6)
            active += result.s_tau < 2.5 * 1.001 or normal.max() > 60.0 * 0.999
    assert active >= 3, "the proposals never made the torque bound or the box bind"


@needs_compiler
def test_the_generated_projection_keeps_the_rate_bound_and_the_realisation_margin(rng):
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    reference = ForcePlanner(hexapod).solve(stance).forces
    generated, plain = ForceProjector(hexapod, "generated"), ForceProjector(hexapod)
    for _ in range(5):
        proposed = reference + rng.normal(scale=60.0, size=(6, 3))
        for extra in ({"reference": reference, "max_change": 10.0},
                      {"realisation_error": 6.0, "realised_s_mu": 1.3}):
            result = generated.project(stance, proposed, **extra)
            expected = plain.project(stance, proposed, **extra)
            assert result.feasible and result.rate_bound_met and result.realisation_bound_met
            np.testing.assert_allclose(result.forces, expected.forces, atol=1e-4 * hexapod.params.weight)


def test_without_a_compiler_the_projection_says_so_and_solves_with_clarabel(tmp_path, monkeypatch):
    monkeypatch.setenv("TWOWALL_SOLVER_CACHE", str(tmp_path / "empty"))
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, gcc or $CC to be found
    monkeypatch.delenv("CC", raising=False)
    hexapod = Hexapod()
    stance = nominal_stance(hexapod)
    projector = ForceProjector(hexapod, "generated")
    with pytest.warns(UserWarning, match="C compiler"):
        result = projector.project(stance, np.zeros((6, 3)))
    assert result.feasible and projector.solver == "clarabel"
    expected = ForceProjector(hexapod).project(stance, np.zeros((6, 3)))
    np.testing.assert_array_equal(result.forces, expected.forces)
    with pytest.raises(SolverUnavailableError, match="C compiler"):
        GeneratedProblem(np.ones((4, 3), bool), 1, 3, np.full(3, 2.0))


@needs_compiler
def test_an_unwritable_cache_says_where_to_point_it_and_the_projection_keeps_clarabel(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("TWOWALL_SOLVER_CACHE", str(blocker / "cache"))  # a directory under a file
    hexapod = Hexapod()
    projector = ForceProjector(hexapod, "generated")
    with pytest.warns(UserWarning, match="TWOWALL_SOLVER_CACHE"):
        result = projector.project(nominal_stance(hexapod), np.zeros((6, 3)))
    assert result.feasible and projector.solver == "clarabel"


def test_build_solvers_without_a_compiler_says_so_and_fails(tmp_path, monkeypatch, capsys):
    from planner.__main__ import main

    monkeypatch.setenv("TWOWALL_SOLVER_CACHE", str(tmp_path / "empty"))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    assert main(["build-solvers"]) == 1
    assert "C compiler" in capsys.readouterr().err


@needs_compiler
def test_build_solvers_builds_each_of_the_filters_layouts_once(tmp_path, monkeypatch):
    """Three stance legs only (the command builds 3 to 6): the four layouts (with and without the
    rate bound and the realisation margin) are four libraries, and building again adds none."""
    from planner.force.projection import build_generated_solvers

    monkeypatch.setenv("TWOWALL_SOLVER_CACHE", str(tmp_path / "cache"))
    assert build_generated_solvers(stance_legs=[3]) == 4
    built = sorted((tmp_path / "cache").glob("*/*.so"))
    assert len(built) == 4
    stamps = [path.stat().st_mtime_ns for path in built]
    assert build_generated_solvers(stance_legs=[3]) == 4
    assert sorted((tmp_path / "cache").glob("*/*.so")) == built
    assert [path.stat().st_mtime_ns for path in built] == stamps
