"""Facts about the terrain suite: reproducible, every family represented, holdouts marked, and
every terrain a valid climb for the planner's checks."""

import numpy as np
import pytest

from planner import (
    FAMILIES,
    Family,
    InvalidInputError,
    SuiteTerrain,
    rounds_to_goal,
    scenarios,
    terrain_suite,
)


def test_the_same_seed_gives_the_same_suite_and_another_seed_another():
    a, b, c = terrain_suite(1), terrain_suite(1), terrain_suite(2)
    assert [e.terrain.to_dict() for e in a] == [e.terrain.to_dict() for e in b]
    assert [e.parameters for e in a] != [e.parameters for e in c]


def test_the_default_suite_has_every_family_and_a_holdout_of_each():
    suite = terrain_suite()
    assert len(suite) >= 24
    families = {f.name for f in FAMILIES}
    assert {e.family for e in suite} == families
    for family in families:
        members = [e for e in suite if e.family == family]
        assert sum(e.holdout for e in members) == 1 and members[-1].holdout
    assert len({e.name for e in suite}) == len(suite)


def test_every_terrain_is_planned_with_enough_rounds_for_its_goal():
    for entry in terrain_suite():
        assert entry.rounds >= rounds_to_goal(entry.terrain)
        assert entry.payload >= 0
        if entry.family == "payload":
            assert entry.payload >= 1.0


def test_a_family_of_ones_own_joins_the_suite_without_changing_the_others():
    wide = Family("wide", lambda rng, name: SuiteTerrain(
        name, "wide", scenarios.parallel(gap=float(rng.uniform(1.2, 1.3))), rounds=5))
    plain, extended = terrain_suite(3, 2), terrain_suite(3, 2, families=(*FAMILIES, wide))
    assert [e.parameters for e in extended[:len(plain)]] == [e.parameters for e in plain]
    assert [e.family for e in extended[len(plain):]] == ["wide", "wide"]
    assert all(1.2 <= -2 * e.terrain.regions_on("left")[0].vertices[0, 0] <= 1.3 for e in extended[-2:])
    with pytest.raises(InvalidInputError, match="unique"):
        terrain_suite(families=(*FAMILIES, FAMILIES[0]))


def test_a_band_missing_leaves_no_region_and_no_solid_in_it():
    terrain = scenarios.banded(band=(0.7, 0.8))
    for region in terrain.regions:
        low, high = region.vertices[:, 2].min(), region.vertices[:, 2].max()
        assert high <= 0.7 or low >= 0.8
    for box in terrain.boxes:
        low, high = box.center[2] - box.half_extents[2], box.center[2] + box.half_extents[2]
        assert high <= 0.7 + 1e-12 or low >= 0.8 - 1e-12
    assert np.all(terrain.goal_com > terrain.start_com - 1e-12)
