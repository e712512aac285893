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
    from rliable import metrics

    data = {m: np.asarray(s, dtype=float).reshape(len(s), -1) for m, s in scores.items()}
    points, intervals = _interval_estimates(data, lambda x: np.array([metrics.aggregate_iqm(x)]), reps, seed)
    return {
        m: Estimate(float(points[m][0]), float(intervals[m][0, 0]), float(intervals[m][1, 0]), len(data[m]))
        for m in data
    }


def probability_of_improvement(x: np.ndarray, y: np.ndarray, *, reps: int = REPS, seed: int = 0) -> Estimate:
    """P(X > Y) + P(X = Y)/2 for a random run of X against one of Y, averaged over tasks (rliable), with a
    stratified bootstrap interval. ``x`` and ``y`` have shape (runs, tasks)."""
    from rliable import metrics

    a, b = (np.asarray(v, dtype=float) for v in (x, y))
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"x and y must have the same tasks (columns); got {a.shape[1]} and {b.shape[1]}")
    points, intervals = _interval_estimates({"pair": [a, b]}, metrics.probability_of_improvement, reps, seed)
    point = float(np.asarray(points["pair"]).ravel()[0])
    lo, hi = (float(v) for v in np.asarray(intervals["pair"]).ravel()[:2])
    return Estimate(point, lo, hi, min(len(a), len(b)))


def _interval_estimates(data: Any, func: Any, reps: int, seed: int) -> tuple[dict, dict]:
    """rliable's stratified bootstrap, reproducible for ``seed``."""
    from rliable import library as rly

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
