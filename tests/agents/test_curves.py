"""Learning curves: episodes binned by environment steps, pooled over seeds with Wilson intervals."""

import json

import numpy as np
import pytest

from agents.curves import learning_curves, plot_learning_curves


def _run(folder, log):
    folder.mkdir()
    (folder / "training.json").write_text(json.dumps({"training_safety": {"episode_log": log}}))
    return folder


def test_episodes_are_binned_by_steps_and_pooled_over_seeds(tmp_path):
    a = _run(tmp_path / "a", [[10, True, False], [40, False, True], [60, False, True]])
    b = _run(tmp_path / "b", [[20, False, True], [90, True, False], [100, True, False]])
    curves = learning_curves([a, b], total_steps=100, bins=2)
    success, falls = curves["success"], curves["falls"]
    np.testing.assert_array_equal(success.steps, [50, 100])
    np.testing.assert_array_equal(success.episodes, [3, 3])
    assert [i.value for i in success.pooled] == pytest.approx([1 / 3, 2 / 3])
    assert [i.value for i in falls.pooled] == pytest.approx([2 / 3, 1 / 3])
    np.testing.assert_allclose(success.per_seed, [[0.5, 0.0], [0.0, 1.0]])
    for interval in success.pooled:   # Wilson's interval around the pooled rate
        assert 0 <= interval.low < interval.value < interval.high <= 1
    path = plot_learning_curves({"ppo": [a, b]}, 100, tmp_path / "curves.png", bins=2)
    assert path.stat().st_size > 0


def test_a_run_without_a_log_says_what_to_do(tmp_path):
    with pytest.raises(FileNotFoundError, match="train the run first"):
        learning_curves([tmp_path], 100)
    (tmp_path / "training.json").write_text(json.dumps({"training_safety": {"episodes": 3}}))
    with pytest.raises(ValueError, match="train it again"):
        learning_curves([tmp_path], 100)
