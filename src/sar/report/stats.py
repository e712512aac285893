"""Statistics over seeds: bootstrap confidence intervals for curves and scores, and rliable's aggregates.

A mean over seeds is never reported without its interval (Agarwal et al. 2021, "Deep RL at the edge of the
statistical precipice", whose library ``rliable`` computes the interquartile mean with stratified bootstrap
intervals and the probability of improvement). With one seed there is no interval: the helpers return the
value itself as both bounds and the figures say "1 seed".
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sar.errors import SarError

CONFIDENCE = 0.95
REPS = 2000


@dataclass(frozen=True)
class Estimate:
    """A point estimate over ``n`` seeds with its ``confidence`` interval [lo, hi]."""

    value: float
    lo: float
    hi: float
    n: int

    def format(self, digits: int = 3) -> str:
        if self.n < 2:
            return f"{self.value:.{digits}f} (1 seed)"
        return f"{self.value:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


def bootstrap_mean(
    values: Sequence[float] | np.ndarray, *, confidence: float = CONFIDENCE, reps: int = REPS, seed: int = 0
) -> Estimate:
    """Mean of ``values`` (one per seed) with a percentile bootstrap interval over seeds."""
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("no values to estimate from")
    mean = float(x.mean())
    if x.size < 2:
        return Estimate(mean, mean, mean, 1)
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(reps, x.size))].mean(axis=1)
    alpha = (1 - confidence) / 2
    lo, hi = np.quantile(means, [alpha, 1 - alpha])
    return Estimate(mean, float(lo), float(hi), int(x.size))


def curve_band(
    curves: Sequence[tuple[Sequence[float], Sequence[float]]],
    *,
    confidence: float = CONFIDENCE,
    reps: int = REPS,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean curve over seeds with a pointwise bootstrap band, on the x values every curve has.

    Each curve is (x, y), e.g. (samples, evaluated success) from one seed's ``evals.csv``; runs evaluated at
    the same steps share their x values, so no interpolation is needed. Returns (x, mean, lo, hi).
    """
    if not curves:
        raise ValueError("no curves")
    common = set(np.asarray(curves[0][0], dtype=float).tolist())
    for x, _ in curves[1:]:
        common &= set(np.asarray(x, dtype=float).tolist())
    xs = np.array(sorted(common))
    if xs.size == 0:
        raise SarError("the curves share no x values (were they evaluated at different steps?)")
    table = np.array(
        [[dict(zip(map(float, x), map(float, y), strict=True))[v] for v in xs] for x, y in curves]
    )
    estimates = [
        bootstrap_mean(table[:, i], confidence=confidence, reps=reps, seed=seed) for i in range(xs.size)
    ]
    return (
        xs,
        np.array([e.value for e in estimates]),
        np.array([e.lo for e in estimates]),
        np.array([e.hi for e in estimates]),
    )


def iqm(scores: Mapping[str, np.ndarray], *, reps: int = REPS, seed: int = 0) -> dict[str, Estimate]:
    """Interquartile mean per method with rliable's stratified bootstrap interval.

    ``scores[method]`` has shape (runs, tasks): one row per seed, one column per evaluation env.
    """
    data = {m: np.asarray(s, dtype=float).reshape(len(s), -1) for m, s in scores.items()}
    points, intervals = _interval_estimates(data, lambda x: np.array([aggregate_iqm(x)]), reps, seed)
    return {
        m: Estimate(float(points[m][0]), float(intervals[m][0, 0]), float(intervals[m][1, 0]), len(data[m]))
        for m in data
    }


def probability_of_improvement(x: np.ndarray, y: np.ndarray, *, reps: int = REPS, seed: int = 0) -> Estimate:
    """P(X > Y) + P(X = Y)/2 for a random run of X against one of Y, averaged over tasks (rliable), with a
    stratified bootstrap interval. ``x`` and ``y`` have shape (runs, tasks)."""
    a, b = (np.asarray(v, dtype=float) for v in (x, y))
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"x and y must have the same tasks (columns); got {a.shape[1]} and {b.shape[1]}")
    points, intervals = _interval_estimates({"pair": [a, b]}, improvement_probability, reps, seed)
    point = float(np.asarray(points["pair"]).ravel()[0])
    lo, hi = (float(v) for v in np.asarray(intervals["pair"]).ravel()[:2])
    return Estimate(point, lo, hi, min(len(a), len(b)))


def aggregate_iqm(scores: np.ndarray) -> float:
    """rliable's ``metrics.aggregate_iqm`` (scipy's 25% ``trim_mean`` over all runs and tasks), the same
    operations without scipy's argument handling: that handling was most of the time of a bootstrap, which
    calls this once per replicate (2,000 per interval)."""
    a = np.asarray(scores, dtype=float).ravel()
    if a.size == 0 or np.isnan(a).any():  # scipy's empty input and its nan_policy "propagate"
        return float("nan")
    low = int(0.25 * a.size)
    high = a.size - low
    return float(np.mean(np.partition(a, (low, high - 1))[low:high]))


def improvement_probability(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``metrics.probability_of_improvement``: per task, the Mann-Whitney U of X over Y divided by
    the number of pairs (= P(X > Y) + P(X = Y)/2, 0.5 where the two columns are equal), averaged over tasks;
    counted over all pairs at once instead of one ``scipy.stats.mannwhitneyu`` call per task. The counts
    are integers and U is a multiple of 0.5, so the result is the same float; the report's bootstraps spent
    three fifths of their time in scipy's per-call overhead (docs/performance.md)."""
    x, y = np.asarray(scores_x, dtype=float), np.asarray(scores_y, dtype=float)
    above = (x[:, None, :] > y[None, :, :]).sum(axis=(0, 1))
    tied = (x[:, None, :] == y[None, :, :]).sum(axis=(0, 1))
    per_task = (above + 0.5 * tied) / (len(x) * len(y))
    per_task[np.isnan(x).any(axis=0) | np.isnan(y).any(axis=0)] = np.nan  # as scipy's nan_policy propagate
    return float(np.mean(per_task))


def _interval_estimates(data: Any, func: Any, reps: int, seed: int) -> tuple[dict, dict]:
    """rliable's stratified bootstrap, reproducible for ``seed``.

    rliable 1.2's ``StratifiedBootstrap.update_indices`` (the IQM's bootstrap over runs) draws from numpy's
    global generator (``np.random.choice``), not from the ``random_state`` it is given, so its intervals
    changed from one call to the next; the global generator is seeded here for the call and put back as it
    was. (``StratifiedIndependentBootstrap``, the probability of improvement's, uses ``random_state``.)
    """
    from rliable import library as rly

    saved = np.random.get_state()  # noqa: NPY002 (rliable draws from the legacy global generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        with warnings.catch_warnings():
            # rliable 1.2 hands arch a RandomState through the keyword arch deprecates; the draws are the same
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            return rly.get_interval_estimates(
                data,
                func,
                reps=reps,
                confidence_interval_size=CONFIDENCE,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(saved)  # noqa: NPY002
