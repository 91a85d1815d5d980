"""The running normalizer against numpy's mean / std over all batches seen."""
import numpy as np
import pytest

from training.normalizer import ObservationNormalizer


def test_running_stats_match_numpy_and_normalize_clips():
    rng = np.random.default_rng(0)
    sizes = {"a": 3, "b": 2}
    norm = ObservationNormalizer(sizes, groups=["a"], clip=5.0)
    batches = [rng.normal([1.0, -2.0, 50.0], [0.5, 3.0, 10.0], size=(n, 3)).astype(np.float32)
               for n in (7, 1, 20)]
    for x in batches:
        norm.update({"a": x, "b": np.zeros((len(x), 2), np.float32)})
    allx = np.concatenate(batches).astype(np.float64)
    np.testing.assert_allclose(norm.stats["a"].mean, allx.mean(0), rtol=1e-12)
    np.testing.assert_allclose(norm.stats["a"].var, allx.var(0), rtol=1e-10)
    assert norm.stats["a"].count == 28

    x = np.array([[1.0, -2.0, 50.0], [1e6, 0.0, 0.0]], np.float32)
    b = np.array([[7.0, 8.0], [9.0, 10.0]], np.float32)
    out = {"a": np.empty((2, 3), np.float32), "b": np.empty((2, 2), np.float32)}
    result = norm.normalize({"a": x, "b": b}, out=out)
    assert result["a"] is out["a"]
    expected = np.clip((x - allx.mean(0)) / np.sqrt(allx.var(0) + norm.epsilon), -5, 5)
    np.testing.assert_allclose(result["a"], expected, rtol=1e-5)
    assert result["a"][1, 0] == 5.0
    np.testing.assert_array_equal(result["b"], b)  # not normalized: passes through


def test_state_dict_round_trip():
    rng = np.random.default_rng(1)
    norm = ObservationNormalizer({"a": 4})
    norm.update({"a": rng.normal(size=(10, 4)).astype(np.float32)})
    other = ObservationNormalizer({"a": 4})
    other.load_state_dict(norm.state_dict())
    x = {"a": rng.normal(size=(3, 4)).astype(np.float32)}
    np.testing.assert_array_equal(norm.normalize(x)["a"], other.normalize(x)["a"])
    with pytest.raises(ValueError, match="groups differ"):
        ObservationNormalizer({"b": 4}).load_state_dict(norm.state_dict())
