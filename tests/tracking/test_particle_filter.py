import numpy as np
import pytest

from tlr.tracking import particle_filter as pf


def test_transition_is_constant_velocity_without_noise():
    s1 = np.array([[10.0, 20, 8, 4, 1.0]])
    s2 = np.array([[8.0, 19, 8, 4, 0.9]])
    s = pf.transition(s1, s2, 2.0, -1.0, 1.0, np.zeros(5), np.random.default_rng(0))
    assert s[0].tolist() == pytest.approx([12.0, 21, 8, 4, 1.1])


def test_normalise_guards_total_collapse():
    w, ok = pf.normalise_log_weights(np.array([-np.inf, -np.inf, np.nan]))
    assert not ok and np.allclose(w, 1 / 3)
    w, ok = pf.normalise_log_weights(np.array([-1000.0, -1001.0, -1e6]))  # exp() would underflow to 0
    assert ok and w.sum() == pytest.approx(1.0) and w[0] > w[1] > w[2] >= 0


def test_sorted_resample_covers_cdf_ending_below_one():
    rng = np.random.default_rng(1)
    w = np.array([0.5, 0.3, 0.2 - 1e-9])  # sums to slightly below 1
    for _ in range(200):
        idx = pf.sorted_resample(w, rng)
        assert idx.shape == (3,) and idx.min() >= 0 and idx.max() <= 2
    counts = np.bincount(np.concatenate([pf.sorted_resample(w, rng) for _ in range(2000)]), minlength=3) / 6000
    assert counts == pytest.approx([0.5, 0.3, 0.2], abs=0.02)


def test_weighted_mean_and_boxes():
    s = np.array([[10.0, 10, 10, 4, 1.0], [20.0, 10, 10, 4, 2.0]])
    m = pf.weighted_mean(s, np.array([0.5, 0.5]))
    assert m.tolist() == pytest.approx([15, 10, 10, 4, 1.5])
    assert pf.particle_boxes(s[:1]).tolist() == [[8, 5, 12, 15]]


def test_likelihood_and_distance():
    assert pf.log_likelihood_from_rho(np.array([1.0]), 0.1)[0] == 0
    assert pf.log_likelihood_from_rho(np.array([0.5]), 0.1)[0] == pytest.approx(-25)
    d = pf.log_distance_weight(np.array([[3.0, 4, 1, 1, 1]]), np.array([0.0, 0.0]), 5.0)
    assert d[0] == pytest.approx(-0.5)
