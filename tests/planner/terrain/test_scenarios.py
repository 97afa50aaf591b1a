"""Facts about the built-in wall profiles: geometry, solids and regions agree."""

import numpy as np
import pytest

from planner import InvalidInputError, Terrain, scenarios


def _on_some_box_face(point, boxes, tol=1e-9):
    for box in boxes:
        local = box.rotation().T @ (point - box.center)
        inside = np.all(np.abs(local) <= box.half_extents + tol)
        on_face = np.any(np.isclose(np.abs(local), box.half_extents, atol=1e-9))
        if inside and on_face:
            return True
    return False


@pytest.mark.parametrize("name", sorted(scenarios.BUILT_IN))
def test_every_region_lies_on_a_solid_face_and_faces_the_gap(name):
    terrain = scenarios.by_name(name)
    for region in terrain.regions:
        for vertex in region.vertices:
            assert _on_some_box_face(vertex, terrain.boxes), (region.name, vertex)
        # the inward normal points toward the middle of the gap (x = 0)
        centroid = region.vertices.mean(axis=0)
        assert region.normal @ (np.array([0.0, centroid[1], centroid[2]]) - centroid) > 0


@pytest.mark.parametrize("name", sorted(scenarios.BUILT_IN))
def test_region_interiors_are_free_of_solids(name):
    """A point just off a region's centroid, on the robot's side, is inside no box."""
    terrain = scenarios.by_name(name)
    for region in terrain.regions:
        probe = region.vertices.mean(axis=0) + 0.005 * region.normal
        for box in terrain.boxes:
            local = box.rotation().T @ (probe - box.center)
            assert not np.all(np.abs(local) < box.half_extents), (region.name, box.name)


def test_steps_faces_are_40_mm_closer_and_200_mm_high():
    terrain = scenarios.steps()
    for wall in ("left", "right"):
        step = terrain.region(f"{wall} step")
        below = terrain.region(f"{wall} below step")
        assert abs(step.plane()[1] - below.plane()[1]) == pytest.approx(0.04)
        z = step.vertices[:, 2]
        assert z.max() - z.min() == pytest.approx(0.2)
    gap = terrain.region("right below step").vertices[0, 0] - terrain.region("left below step").vertices[0, 0]
    assert gap == pytest.approx(1.23)


def test_obstacle_splits_each_wall_in_three_and_each_region_keeps_legs_on_its_side():
    terrain = scenarios.obstacle()
    obstacle = next(b for b in terrain.boxes if b.name == "obstacle")
    low, high = obstacle.center - obstacle.half_extents, obstacle.center + obstacle.half_extents
    assert len(terrain.regions_on("left")) == len(terrain.regions_on("right")) == 3
    for wall in ("left", "right"):
        lower, front, upper = (terrain.region(f"{wall} {name}") for name in ("lower", "front", "upper"))
        assert lower.vertices[:, 2].max() < low[2] and upper.vertices[:, 2].min() > high[2]
        assert front.vertices[:, 1].min() > high[1]
        # each region's clearance half-space is the obstacle's face on that region's side, moved
        # out by the margin regions keep from solids
        m = scenarios.EDGE_MARGIN
        for region, face in ((lower, low[2] - m), (upper, -high[2] - m), (front, -high[1] - m)):
            assert region.clearance.shape == (1, 4) and region.clearance[0, 3] == pytest.approx(face)
            assert np.all(region.vertices @ region.clearance[0, :3] <= region.clearance[0, 3])
    # the start is underneath the obstacle and the goal above it
    assert low[1] < terrain.start_com[1] < high[1] and terrain.start_com[2] < low[2]
    assert terrain.goal_com[2] > high[2]


@pytest.mark.parametrize("alpha", [0.0, 20.0, -15.0])
def test_angled_walls_keep_the_middle_legs_distance(alpha):
    terrain = scenarios.angled(alpha)
    left, right = terrain.region("left"), terrain.region("right")
    # where each wall crosses y = 0 (at the body height): x = -0.615 and +0.615
    for region, x in ((left, -0.615), (right, 0.615)):
        n, d = region.plane()
        assert n @ np.array([x, 0.0, 0.7]) == pytest.approx(d)
    angle = np.degrees(np.arccos(-left.normal @ right.normal))
    assert angle == pytest.approx(abs(alpha), abs=1e-9)


def test_scenarios_round_trip_through_a_file(tmp_path):
    terrain = scenarios.obstacle()
    terrain.save(tmp_path / "t.json")
    loaded = Terrain.load(tmp_path / "t.json")
    assert [r.name for r in loaded.regions] == [r.name for r in terrain.regions]
    assert np.allclose(loaded.boxes[-1].center, terrain.boxes[-1].center)
    for a, b in zip(loaded.regions, terrain.regions):
        np.testing.assert_array_equal(a.clearance, b.clearance)
    yaml_path = tmp_path / "t.yaml"
    terrain.with_mu(0.7).save(yaml_path)
    again = Terrain.load(yaml_path)
    assert all(r.mu == 0.7 for r in again.regions)
    assert all(np.array_equal(a.clearance, b.clearance) for a, b in zip(again.regions, terrain.regions))


def test_bad_scenario_arguments_raise():
    with pytest.raises(InvalidInputError):
        scenarios.angled(90.0)
    with pytest.raises(InvalidInputError):
        scenarios.parallel(mu=0.0)
    with pytest.raises(InvalidInputError):
        scenarios.by_name("tree")
    region = scenarios.parallel().regions[0]
    from dataclasses import replace

    with pytest.raises(InvalidInputError, match="clearance"):
        replace(region, clearance=[[0.0, 0.0, 0.0, 1.0]])
    with pytest.raises(InvalidInputError, match="clearance"):
        replace(region, clearance=[0.0, 0.0, 1.0])
