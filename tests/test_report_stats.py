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


def test_the_fast_aggregates_give_rliables_floats_exactly():
    """The report's bootstraps call these 2,000 times per interval in place of rliable's (sar.report.stats):
    the same float for every shape, with ties, equal columns, and NaN."""
    from rliable import metrics

    from sar.report.stats import aggregate_iqm, improvement_probability

    rng = np.random.default_rng(0)
    for trial in range(300):
        runs_x, runs_y, tasks = rng.integers(1, 7), rng.integers(1, 7), rng.integers(1, 5)
        levels = rng.integers(2, 6)  # few distinct values: many ties
        x = rng.integers(0, levels, (runs_x, tasks)) / levels if trial % 2 else rng.random((runs_x, tasks))
        y = rng.integers(0, levels, (runs_y, tasks)) / levels if trial % 2 else rng.random((runs_y, tasks))
        if trial % 7 == 0:
            y = x.copy()  # rliable's equal-columns branch
        if trial % 11 == 0:
            x[0, 0] = np.nan
        want_p, got_p = metrics.probability_of_improvement(x, y), improvement_probability(x, y)
        want_q, got_q = metrics.aggregate_iqm(x), aggregate_iqm(x)
        assert (np.isnan(want_p) and np.isnan(got_p)) or want_p == got_p, (x, y)
        assert (np.isnan(want_q) and np.isnan(got_q)) or want_q == got_q, x


def test_bootstrap_intervals_are_the_same_on_every_call_and_leave_numpys_global_generator_alone():
    """rliable's IQM bootstrap draws from np.random's global generator (sar.report.stats): unseeded, three
    seeds' interval moved between two calls of one report."""
    scores = {
        "e2e": np.array([[0.498, 0.52, 0.50, 0.27], [0.526, 0.528, 0.528, 0.28], [0.44, 0.452, 0.402, 0.288]])
    }
    first = iqm(scores)
    np.random.seed(123)  # noqa: NPY002 (the global generator is what is tested)
    expected_next = np.random.random()  # noqa: NPY002
    np.random.seed(123)  # noqa: NPY002 (the global generator is what is tested)
    again = iqm(scores)
    assert np.random.random() == expected_next  # noqa: NPY002 (the caller's stream, untouched)
    assert first == again and first["e2e"].lo < first["e2e"].value < first["e2e"].hi
    other = np.array([[0.3, 0.2, 0.25, 0.1], [0.35, 0.3, 0.2, 0.15]])
    assert probability_of_improvement(scores["e2e"], other) == probability_of_improvement(
        scores["e2e"], other
    )
