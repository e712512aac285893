"""Statistics over seeds against values worked out by hand on tiny arrays."""

from __future__ import annotations

import numpy as np
import pytest

from sar.report.stats import bootstrap_mean, curve_band, iqm, probability_of_improvement


def test_constant_values_have_a_zero_width_interval():
    e = bootstrap_mean([2.0, 2.0, 2.0])
    assert (e.value, e.lo, e.hi, e.n) == (2.0, 2.0, 2.0, 3)


def test_two_values_bootstrap_to_the_extremes():
    # resampled means of {0, 1} are 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4: the 2.5% and 97.5%
    # quantiles are 0 and 1
    e = bootstrap_mean([0.0, 1.0], reps=4000)
    assert e.value == 0.5 and e.lo == 0.0 and e.hi == 1.0


def test_one_seed_has_no_interval_and_says_so():
    e = bootstrap_mean([0.3])
    assert (e.lo, e.hi, e.n) == (0.3, 0.3, 1) and e.format() == "0.300 (1 seed)"
    with pytest.raises(ValueError, match="no values"):
        bootstrap_mean([])


def test_curve_band_uses_the_steps_every_curve_has():
    x, mean, lo, hi = curve_band([([0, 10, 20], [0.0, 0.2, 0.4]), ([0, 10], [0.2, 0.4])])
    np.testing.assert_allclose(x, [0, 10])
    np.testing.assert_allclose(mean, [0.1, 0.3])
    assert np.all(lo <= mean) and np.all(mean <= hi)
    with pytest.raises(ValueError, match="share no x"):
        curve_band([([0, 10], [0, 1]), ([5, 15], [0, 1])])


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 scores: the IQM drops the lowest 2 and the highest 2 and averages 3, 4, 5, 6 -> 4.5
    est = iqm({"a": np.array([[1.0], [2.0], [3.0], [4.0], [5.0], [6.0], [7.0], [100.0]])}, reps=200)
    assert est["a"].value == pytest.approx(4.5)
    assert est["a"].lo <= 4.5 <= est["a"].hi and est["a"].n == 8


def test_probability_of_improvement_counts_pairs():
    # pairs (x, y): (1, 0) win, (1, 3) loss, (2, 0) win, (2, 3) loss -> 2 of 4
    half = probability_of_improvement(np.array([[1.0], [2.0]]), np.array([[0.0], [3.0]]), reps=200)
    assert half.value == pytest.approx(0.5)
    always = probability_of_improvement(np.array([[5.0], [6.0]]), np.array([[1.0], [2.0]]), reps=200)
    assert (always.value, always.lo, always.hi) == (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(np.ones((2, 2)), np.ones((2, 3)))
