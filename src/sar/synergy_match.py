"""Do two fits find the same synergies? Match the muscle patterns of two bases one to one and score them.

Muscle-synergy studies compare synergies across subjects or sessions by pairing each synergy of one set
with one of the other so that the summed similarity is largest (the Hungarian method) and reading the
paired cosine similarities (d'Avella et al. 2003, Nat. Neurosci. 6:300; Cheung et al. 2005, J. Neurosci.
25:6419). Here the sets are two :class:`sar.synergies.SynergyBasis` fits, of two seeds of a play run, of two
learners, or of two budgets, and a synergy is its muscle pattern (:attr:`SynergyBasis.patterns`). A
coordinate's sign is arbitrary (the fit fixes it by a rule of its own, the largest weight positive, which two
fits can meet on different muscles), so similarity is the absolute cosine.

Chance is not zero: paired after the best matching, random patterns look alike too, more so the more
synergies and the fewer muscles. So the pairing's score comes with its chance level, the same score of the
first basis against isotropic random patterns of the second's shape (median and 95th percentile of
``draws`` seeded draws). The spans are compared as well, by the mean squared cosine of their principal
angles (1: the same subspace), against the same random draws (expected value max(N_a, N_b) / M).

Isotropic chance is a weak null for spans: a span that only follows which muscles vary most beats it. Where
the recordings are at hand, :func:`span_vaf` asks how much of one play run's activations another fit's span
explains (cross-validated VAF, as in Cheung et al. 2005), and :func:`muscles_vaf` gives the null that keeps
that: the axes of the N muscles that vary most in the other fit's recording, a span with no synergy in it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from sar.errors import SarError
from sar.synergies import Space, SynergyBasis, SynergyFitWarning

CHANCE_DRAWS = 200
"""Random pattern sets behind each chance level: its median moves by about 0.002 between seeds."""
CHANCE_QUANTILE = 0.95
"""The upper chance level printed beside the median: a score above it is unlikely for random patterns."""


@dataclass(frozen=True)
class Match:
    """The best one-to-one pairing of basis ``a``'s synergies with basis ``b``'s, and how alike they are."""

    pairs: tuple[tuple[int, int], ...]
    """(synergy of a, synergy of b), in a's order; min(N_a, N_b) pairs."""
    similarity: tuple[float, ...]
    """|cos| of each pair's muscle patterns."""
    chance: float
    """The mean of ``similarity`` that ``a`` reaches against random patterns of ``b``'s shape (median)."""
    chance_high: float
    """The same at :data:`CHANCE_QUANTILE` of the draws."""
    span: float
    """Mean squared cosine of the principal angles between the two spans (1: the same subspace)."""
    span_chance: float
    """``span`` of ``a`` against random subspaces of ``b``'s dimension (median of the draws; expected
    max(N_a, N_b) / M)."""
    span_chance_high: float
    """The same at :data:`CHANCE_QUANTILE`."""

    @property
    def mean(self) -> float:
        return float(np.mean(self.similarity))

    def count_above(self, threshold: float) -> int:
        """How many pairs are at least ``threshold`` alike (0.9 is a common "same synergy" line)."""
        return int(sum(s >= threshold for s in self.similarity))


def _unit_rows(patterns: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(patterns, axis=1, keepdims=True)
    if np.any(norms == 0):
        raise SarError("a synergy has an all-zero muscle pattern: nothing to compare")
    return patterns / norms


def _best_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of ``a`` paired with rows of ``b`` (unit rows) for the largest summed |cos|."""
    from scipy.optimize import linear_sum_assignment  # scipy comes with scikit-learn; imported on use

    cosines = np.abs(a @ b.T)
    rows, cols = linear_sum_assignment(cosines, maximize=True)
    return rows, cols, cosines[rows, cols]


def _span_overlap(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.linalg import subspace_angles

    angles = subspace_angles(a.T, b.T)  # one angle per dimension of the smaller span
    return float(np.mean(np.cos(angles) ** 2))


def match(a: SynergyBasis, b: SynergyBasis, draws: int = CHANCE_DRAWS, seed: int = 0) -> Match:
    """Pair ``a``'s synergies with ``b``'s one to one (largest summed |cos| of their muscle patterns) and
    score the pairing and the spans, each beside its chance level (see the module's docstring)."""
    if a.n_muscles != b.n_muscles:
        raise SarError(
            f"the bases have {a.n_muscles} and {b.n_muscles} muscles: compare fits of the same body"
        )
    if a.space is not b.space:
        raise SarError(
            f"one basis is in {a.space.value} space and the other in {b.space.value} space: compare fits "
            "of the same kind"
        )
    pa, pb = _unit_rows(a.patterns), _unit_rows(b.patterns)
    rows, cols, sims = _best_pairs(pa, pb)
    rng = np.random.default_rng(seed)
    paired, spans = [], []
    for _ in range(draws):
        random = _unit_rows(rng.standard_normal(pb.shape))
        paired.append(float(np.mean(_best_pairs(pa, random)[2])))
        spans.append(_span_overlap(pa, random))
    order = np.argsort(rows)
    return Match(
        pairs=tuple((int(rows[i]), int(cols[i])) for i in order),
        similarity=tuple(float(sims[i]) for i in order),
        chance=float(np.median(paired)),
        chance_high=float(np.quantile(paired, CHANCE_QUANTILE)),
        span=_span_overlap(pa, pb),
        span_chance=float(np.median(spans)),
        span_chance_high=float(np.quantile(spans, CHANCE_QUANTILE)),
    )


def _centred(frames: np.ndarray, muscles: int) -> tuple[np.ndarray, float]:
    frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != muscles:
        raise SarError(f"frames of shape {frames.shape} do not fit a basis of {muscles} muscles")
    centred = frames - frames.mean(axis=0)
    total = float(np.sum(centred**2))
    if total == 0:
        raise SarError("the recording does not vary: no variance to explain")
    return centred, total


def span_vaf(basis: SynergyBasis, frames: np.ndarray) -> float:
    """VAF of (frames x muscles) ``frames`` by their projection onto ``basis``'s span, both centred on the
    frames' own mean: how much of a recording the directions of a fit explain, wherever that fit's data
    sat. On its own fitting data it equals :meth:`SynergyBasis.reconstruction_vaf`."""
    from scipy.linalg import orth

    centred, total = _centred(frames, basis.n_muscles)
    span = orth(basis.patterns.T)  # M x rank, orthonormal: dependent patterns add no direction
    return float(np.sum((centred @ span) ** 2)) / total


def muscles_vaf(frames: np.ndarray, reference: np.ndarray, n: int) -> float:
    """VAF of ``frames`` by the axes of the ``n`` muscles that vary most in ``reference`` (another
    recording, or the same): a span that knows which muscles move and nothing of how they move together,
    the null for :func:`span_vaf` of a fit made on ``reference``."""
    centred, total = _centred(frames, np.shape(reference)[1])
    most = np.argsort(np.var(np.asarray(reference, dtype=np.float64), axis=0))[::-1][:n]
    return float(np.sum(centred[:, most] ** 2)) / total


def vaf_tables(bases: list[SynergyBasis], recordings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Rows: each recording (``recordings[k]`` the one ``bases[k]`` was fitted on); columns: each fit. The
    :func:`span_vaf` of the recording by that fit's span, and the :func:`muscles_vaf` of it by the N most
    varying muscles of that fit's recording, N the fit's synergies (the null: no synergy in it)."""
    spans = np.array([[span_vaf(b, x) for b in bases] for x in recordings])
    most = np.array(
        [
            [muscles_vaf(x, y, b.n_synergies) for b, y in zip(bases, recordings, strict=True)]
            for x in recordings
        ]
    )
    return spans, most


@dataclass(frozen=True)
class SplitHalf:
    """One recording's even and odd episodes fitted apart (:func:`split_half`): the fit's own noise, the
    floor below which two fits cannot be told apart."""

    match: Match
    vaf_across: float
    """:func:`span_vaf` of the odd episodes by the even episodes' fit."""
    vaf_own: float
    """:func:`span_vaf` of the odd episodes by their own fit."""
    warnings: tuple[str, ...] = ()
    """What the two fits warned (:class:`sar.synergies.SynergyFitWarning`), such as an ICA that did not
    converge: its span is exact, its directions less so."""


def split_half(
    episodes: list[np.ndarray],
    n_synergies: int,
    space: Space | str = Space.ACTIVATION,
    seed: int = 0,
    draws: int = CHANCE_DRAWS,
) -> SplitHalf:
    """Fit ``n_synergies`` (:meth:`SynergyBasis.fit`, ``seed``) on the even and on the odd ``episodes``
    (each a frames x muscles array) apart and compare the two fits. Whole episodes go to one half, so the
    halves share no stretch of one trajectory."""
    if len(episodes) < 4:
        raise SarError(f"a split-half check needs at least 4 episodes; the recording has {len(episodes)}")
    even = np.concatenate(episodes[0::2])
    odd = np.concatenate(episodes[1::2])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SynergyFitWarning)
        a = SynergyBasis.fit(even, n_synergies, seed=seed, space=space)
        b = SynergyBasis.fit(odd, n_synergies, seed=seed, space=space)
    said = tuple(dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, SynergyFitWarning)))
    return SplitHalf(match(a, b, draws=draws, seed=seed), span_vaf(a, odd), span_vaf(b, odd), said)
