"""The synergistic action representation: SAR := |T_ICA(T_PCA(M))| (paper, Sec. "Synergy Acquisition").

A :class:`SynergyBasis` is fitted on a (frames x muscles) matrix of recorded activations: PCA keeps the
first ``n`` components, FastICA unmixes them into ``n`` independent sources, and each source is min-max
scaled to [-1, 1] so that a policy's output in [-1, 1]^n is a valid point of the synergy space. Decoding
``SAR(z) = PCA^-1(ICA^-1(scale^-1(z)))`` is one affine map from [-1, 1]^n to the full space.

Choices the paper leaves open, made explicit here:

* PCA is fitted once with all components; the VAF curve and the first ``n`` components come from that
  single fit (the reference refits PCA per candidate ``n``).
* FastICA is seeded and its whitening is a named option (scikit-learn >= 1.3 changed the default, which
  is why the tutorial's shipped files cannot be refitted).
* ICA sources have no natural order or sign. We order them by the variance each accounts for in the data
  (largest first), so that "the first 8 synergies" (paper, Sec. "SAR transfer learning on Real World
  Objects") means the most informative ones, and flip each so that its largest muscle weight is positive.
* ``space`` says what the data are (muscle activations, or the env's actions) and ``decoding`` what the
  action wrapper does with a decoded point (see :class:`Decoding`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sar._npz import read_npz, write_npz
from sar.errors import SarError

FORMAT_VERSION = 1
FILE_KIND = "synergy-basis"
Whiten = Literal["unit-variance", "arbitrary-variance"]
_ARRAYS = (
    "pca_mean",
    "pca_components",
    "ica_mean",
    "ica_mixing",
    "ica_unmixing",
    "source_min",
    "source_max",
    "vaf",
)


class Space(StrEnum):
    """What the fitted data are, and so what :meth:`SynergyBasis.decode` returns."""

    ACTIVATION = "activation"
    """Muscle activations in [0, 1] (MuJoCo ``data.act``): the paper's muscle synergies."""
    ACTION = "action"
    """The env's own action values (robots: joint targets or torques, paper Sec. "Extending SAR")."""


class Decoding(StrEnum):
    """How the action wrapper turns a decoded point into the action sent to the env."""

    INVERSE = "inverse"
    """Activation-space basis: clip the decoded activations into the range the env can reach and map
    them through the inverse of the env's action -> control transform, so the muscles are driven towards
    exactly the decoded pattern. The default for activation-space bases."""
    DIRECT = "direct"
    """Send the decoded values to the env as actions unchanged. For activation-space bases this is the
    MyoSuite SAR tutorial's behaviour (on the hand envs the env's sigmoid then distorts the pattern); for
    action-space bases it is the only meaningful choice."""


class SynergyFitWarning(UserWarning):
    """The fit finished but something about it deserves a look (e.g. FastICA did not converge)."""


def as_enum(enum: type[StrEnum], value: Any, name: str) -> Any:
    try:
        return enum(value)
    except ValueError:
        choices = ", ".join(member.value for member in enum)
        raise SarError(f"{name} must be one of {choices}; got {value!r}") from None


def check_activations(activations: Any, *, name: str = "activations") -> np.ndarray:
    """Return ``activations`` as a float64 (frames x muscles) array, or raise a clear ``SarError``."""
    array = np.asarray(activations, dtype=np.float64)
    if array.ndim != 2:
        raise SarError(
            f"{name} must be a 2-D array (frames x muscles); got shape {array.shape}"
            + ("; reshape a single frame with x[None, :]" if array.ndim == 1 else "")
        )
    if array.shape[0] < 2 or array.shape[1] < 1:
        raise SarError(f"{name} needs at least 2 frames and 1 muscle; got shape {array.shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0])
        raise SarError(
            f"{name} contain {int(bad.sum())} NaN or inf values in {rows.size} frames "
            f"(first at frame {int(rows[0])}); drop those frames before fitting"
        )
    return array


def fit_reporting_warnings(
    activations: Any, n_synergies: int, **kwargs: Any
) -> tuple[SynergyBasis, list[str]]:
    """:meth:`SynergyBasis.fit`, with its :class:`SynergyFitWarning` messages returned instead of raised or
    printed (for the CLI and for run logs, which show them as one line each)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SynergyFitWarning)
        basis = SynergyBasis.fit(activations, n_synergies, **kwargs)
    return basis, [str(w.message) for w in caught if issubclass(w.category, SynergyFitWarning)]


def vaf_curve(activations: Any) -> np.ndarray:
    """Variance accounted for by the first 1..K principal components, from a single PCA fit.

    Args:
        activations: (frames x muscles) array.

    Returns:
        Non-decreasing array of length K = min(frames, muscles); entry k-1 is the VAF of k components.
    """
    from sklearn.decomposition import PCA

    array = check_activations(activations)
    pca = PCA(svd_solver="full").fit(array)
    return _cumulative_vaf(pca)


def _cumulative_vaf(pca: Any) -> np.ndarray:
    total = pca.explained_variance_ratio_.sum()
    ratio = pca.explained_variance_ratio_ / total if total > 0 else pca.explained_variance_ratio_
    return np.minimum(np.cumsum(ratio), 1.0)


def n_for_vaf(vaf: np.ndarray, threshold: float = 0.8) -> int:
    """Smallest number of components whose VAF reaches ``threshold`` (paper: 0.8 gave N = 20)."""
    if not 0.0 < threshold <= 1.0:
        raise SarError(f"VAF threshold must lie in (0, 1]; got {threshold}")
    reached = np.nonzero(np.asarray(vaf) >= threshold - 1e-12)[0]
    if reached.size == 0:
        raise SarError(f"no number of components reaches VAF {threshold} (max {float(np.max(vaf)):.4f})")
    return int(reached[0]) + 1


@dataclass(frozen=True, eq=False)
class SynergyBasis:
    """A fitted SAR: decode maps synergy coordinates in [-1, 1]^N to the full space (N -> M).

    Shapes, with P PCA components (P = N, except for a :meth:`subset`): ``pca_components`` (P x M),
    ``pca_mean`` (M,), ``ica_mixing`` (P x N, sources -> PCA scores), ``ica_unmixing`` (N x P),
    ``ica_mean`` (P,), ``source_min`` / ``source_max`` (N,) the range of each fitted source (mapped to
    -1 / +1), ``vaf`` (K,) the cumulative VAF curve of the fitting data.
    """

    pca_mean: np.ndarray
    pca_components: np.ndarray
    ica_mean: np.ndarray
    ica_mixing: np.ndarray
    ica_unmixing: np.ndarray
    source_min: np.ndarray
    source_max: np.ndarray
    vaf: np.ndarray
    space: Space = Space.ACTIVATION
    decoding: Decoding = Decoding.INVERSE
    info: dict[str, Any] = field(default_factory=dict)
    """Provenance: fit seed, whitening, source description, synergy indices of a subset."""

    def __post_init__(self) -> None:
        p, m = self.pca_components.shape
        k = self.ica_mixing.shape[1] if self.ica_mixing.ndim == 2 else -1
        shapes = {
            "pca_mean": (m,),
            "ica_mean": (p,),
            "ica_mixing": (p, k),
            "ica_unmixing": (k, p),
            "source_min": (k,),
            "source_max": (k,),
        }
        for key, shape in shapes.items():
            if getattr(self, key).shape != shape:
                raise SarError(f"{key} has shape {getattr(self, key).shape}, expected {shape}")
        if self.space is Space.ACTION and self.decoding is Decoding.INVERSE:
            raise SarError("an action-space basis decodes to actions already; use decoding='direct'")
        half = (self.source_max - self.source_min) / 2.0
        mid = (self.source_max + self.source_min) / 2.0
        to_full = self.ica_mixing.T @ self.pca_components  # sources -> full space (N x M)
        object.__setattr__(self, "_decode_matrix", half[:, None] * to_full)
        object.__setattr__(
            self, "_decode_offset", mid @ to_full + self.ica_mean @ self.pca_components + self.pca_mean
        )

    # ------------------------------------------------------------------ fitting
    @classmethod
    def fit(
        cls,
        activations: Any,
        n_synergies: int,
        seed: int = 0,
        space: Space | str = Space.ACTIVATION,
        decoding: Decoding | str | None = None,
        whiten: Whiten = "unit-variance",
        max_iter: int = 1000,
        tol: float = 1e-4,
        source: dict[str, Any] | None = None,
    ) -> SynergyBasis:
        """Fit PCA(n) -> FastICA -> min-max scaling on (frames x muscles) data.

        Args:
            activations: (frames x muscles) array of recorded activations (or actions, with space='action').
            n_synergies: N, the number of synergies (paper: 20, where VAF passes 0.8).
            seed: seeds FastICA (and PCA's solver); two fits with one seed give identical arrays.
            space: what the data are; see :class:`Space`.
            decoding: what the wrapper sends to the env; default 'inverse' for activations, 'direct' for
                actions.
            whiten: FastICA's whitening ('unit-variance' is scikit-learn's default since 1.3;
                'arbitrary-variance' is the old ``whiten=True``). Min-max scaling makes the two equivalent
                up to the fit's numerics.
            max_iter, tol: FastICA's stopping rule (tol is scikit-learn's default); a fit that does not
                converge warns with :class:`SynergyFitWarning` and records ``ica_converged: false``.
            source: free-form provenance stored in the file header (env id, frames, policy, ...).
        """
        space = as_enum(Space, space, "space")
        decoding = as_enum(
            Decoding,
            decoding
            if decoding is not None
            else (Decoding.INVERSE if space is Space.ACTIVATION else "direct"),
            "decoding",
        )
        if whiten not in ("unit-variance", "arbitrary-variance"):
            raise SarError(f"whiten must be 'unit-variance' or 'arbitrary-variance'; got {whiten!r}")
        data = check_activations(activations)
        frames, muscles = data.shape
        if isinstance(n_synergies, bool) or not isinstance(n_synergies, int | np.integer) or n_synergies < 1:
            raise SarError(f"n_synergies must be a positive integer; got {n_synergies!r}")
        n = int(n_synergies)
        if n > muscles:
            raise SarError(f"n_synergies={n} is larger than the number of muscles ({muscles})")
        if frames <= n:
            raise SarError(f"{frames} frames are too few for {n} synergies; record more than {n} frames")

        # scikit-learn is imported where a fit needs it: it costs ~2 s at startup, and loading, decoding
        # and every CLI command but `sar fit` / `sar play` do not
        import sklearn
        from sklearn.decomposition import PCA
        from sklearn.preprocessing import MinMaxScaler

        pca = PCA(svd_solver="full", random_state=seed).fit(data)
        vaf = _cumulative_vaf(pca)
        variances = pca.explained_variance_[:n]
        rank_tol = max(float(pca.explained_variance_[0]), 1e-300) * 1e-12
        if variances[-1] <= rank_tol:
            rank = int(np.sum(pca.explained_variance_ > rank_tol))
            raise SarError(f"the data have rank {rank}, fewer than n_synergies={n}; choose n <= {rank}")
        components = pca.components_[:n]
        scores = (data - pca.mean_) @ components.T

        ica = _fit_ica(scores, n, whiten, seed, max_iter, tol)
        if not ica.converged and ica.fallback is None:
            # The span (and so decode/encode) is exact regardless; only the rotation inside it is not
            # a fixed point of FastICA. Near-Gaussian data (random play) often does this.
            warnings.warn(
                f"FastICA did not converge in {max_iter} iterations (tol {tol}); the basis spans the same "
                "PCA subspace but its synergies may not be independent. Record more (or less random) "
                "frames, or raise max_iter.",
                SynergyFitWarning,
                stacklevel=2,
            )
        if ica.fallback is not None:
            worst = max(a["rotation_condition"] or np.inf for a in ica.attempts)
            warnings.warn(
                f"FastICA returned a near-singular unmixing for seeds {[a['seed'] for a in ica.attempts]} "
                f"(rotation condition up to {worst:.1e}): decode would not span {n} dimensions; the basis "
                "uses the whitened PCA components instead (header: ica_fallback). Record more (or more "
                "varied) frames, or fewer synergies.",
                SynergyFitWarning,
                stacklevel=2,
            )
        sources, mixing, unmixing, converged = ica.sources, ica.mixing, ica.unmixing, ica.converged

        # Order sources by the variance they account for in the full space; largest muscle weight positive.
        patterns = mixing.T @ components  # (N x M): one muscle pattern per unit source
        share = sources.var(axis=0) * np.sum(patterns**2, axis=1)
        order = np.argsort(-share, kind="stable")
        peak = patterns[order, np.argmax(np.abs(patterns[order]), axis=1)]
        signs = np.where(peak < 0, -1.0, 1.0)
        mixing = mixing[:, order] * signs
        unmixing = unmixing[order] * signs[:, None]
        sources = sources[:, order] * signs

        scaler = MinMaxScaler(feature_range=(-1, 1)).fit(sources)
        return cls(
            pca_mean=pca.mean_.copy(),
            pca_components=components.copy(),
            ica_mean=ica.mean.copy(),
            ica_mixing=np.ascontiguousarray(mixing),
            ica_unmixing=np.ascontiguousarray(unmixing),
            source_min=scaler.data_min_.copy(),
            source_max=scaler.data_max_.copy(),
            vaf=vaf,
            space=space,
            decoding=decoding,
            info={
                "fit_seed": int(seed),
                "whiten": whiten,
                "ica_iterations": ica.iterations,
                "ica_converged": converged,
                "ica_seed": ica.seed,
                "ica_fallback": ica.fallback,
                "unmixing_condition": float(np.linalg.cond(unmixing)),
                "ica_attempts": ica.attempts,
                "frames": int(frames),
                "sklearn_version": sklearn.__version__,
                "source": dict(source or {}),
                "synergy_indices": list(range(n)),
            },
        )

    @classmethod
    def random(
        cls, activations: Any, n_synergies: int, seed: int = 0, space: Space | str = Space.ACTIVATION
    ) -> SynergyBasis:
        """A representation of SAR's shapes with no structure from the data: a random orthonormal
        "PCA" (N x M) and a random Gaussian "unmixing" (N x N), centred on the data and min-max scaled on
        their sources exactly as :meth:`fit` scales its ICA sources (paper, appendix ablation "SAR versus
        random representations"). ``vaf`` holds the cumulative VAF of the random directions."""
        space = as_enum(Space, space, "space")
        data = check_activations(activations)
        muscles = data.shape[1]
        if isinstance(n_synergies, bool) or not 1 <= int(n_synergies) <= muscles:
            raise SarError(f"n_synergies must be an integer in 1..{muscles}; got {n_synergies!r}")
        n = int(n_synergies)
        rng = np.random.default_rng(seed)
        q, _ = np.linalg.qr(rng.standard_normal((muscles, n)))
        components = q.T  # orthonormal rows
        mean = data.mean(axis=0)
        scores = (data - mean) @ components.T
        unmixing = rng.standard_normal((n, n))
        ica_mean = scores.mean(axis=0)
        sources = (scores - ica_mean) @ unmixing.T
        centred = data - mean
        total = float(np.sum(centred**2))
        captured = np.cumsum(np.sum(scores**2, axis=0))  # orthonormal directions: variances add up
        vaf = captured / total if total > 0 else np.ones(n)
        return cls(
            pca_mean=mean,
            pca_components=np.ascontiguousarray(components),
            ica_mean=ica_mean,
            ica_mixing=np.linalg.inv(unmixing),
            ica_unmixing=unmixing,
            source_min=sources.min(axis=0),
            source_max=sources.max(axis=0),
            vaf=vaf,
            space=space,
            decoding=Decoding.INVERSE if space is Space.ACTIVATION else Decoding.DIRECT,
            info={"random": True, "seed": int(seed), "frames": int(data.shape[0]),
                  "synergy_indices": list(range(n))},
        )  # fmt: skip

    # ------------------------------------------------------------------ shapes
    @property
    def n_synergies(self) -> int:
        """N, the dimension of the synergy space."""
        return int(self.ica_mixing.shape[1])

    @property
    def n_muscles(self) -> int:
        """M, the dimension of the full (muscle or action) space."""
        return int(self.pca_components.shape[1])

    @property
    def explained_vaf(self) -> float:
        """VAF of the fit's PCA subspace (its P components), on its fitting data. For a :meth:`subset` that
        is the VAF of the fit it was taken from, not of its own N synergies, which span less: their VAF
        needs the data (:meth:`reconstruction_vaf`)."""
        return float(self.vaf[self.n_components_fitted - 1])

    @property
    def is_subset(self) -> bool:
        """True for a :meth:`subset` of a fit: fewer synergies than the fit's PCA components."""
        return self.n_components_fitted > self.n_synergies

    @property
    def n_components_fitted(self) -> int:
        """P, the number of PCA components of the fit (N, or more for a subset)."""
        return int(self.pca_components.shape[0])

    @property
    def patterns(self) -> np.ndarray:
        """(N, M): each synergy's muscle pattern, the change of ``decode(z)`` per unit of its coordinate (the
        rows of decode's matrix). A pattern's sign is that of its coordinate's, which has none of its own."""
        return self._decode_matrix.copy()  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ maps
    def decode(self, z: Any) -> np.ndarray:
        """SAR(z): synergy coordinates (..., N), nominally in [-1, 1], to the full space (..., M)."""
        z = np.asarray(z, dtype=np.float64)
        if z.ndim == 0 or z.shape[-1] != self.n_synergies:
            raise SarError(f"z must have last dimension {self.n_synergies} (N); got shape {z.shape}")
        return z @ self._decode_matrix + self._decode_offset  # type: ignore[attr-defined]

    def encode(self, x: Any) -> np.ndarray:
        """Inverse of :meth:`decode` on the basis' span: full-space points (..., M) to coordinates (..., N).

        Points off the span are projected onto it; points outside the fitted range give |z| > 1.
        """
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 0 or x.shape[-1] != self.n_muscles:
            raise SarError(f"x must have last dimension {self.n_muscles} (M); got shape {x.shape}")
        scores = (x - self.pca_mean) @ self.pca_components.T
        sources = (scores - self.ica_mean) @ self.ica_unmixing.T
        return 2.0 * (sources - self.source_min) / (self.source_max - self.source_min) - 1.0

    def reconstruction_vaf(self, activations: Any) -> float:
        """VAF of ``decode(encode(x))`` on (frames x muscles) data: 1 - SSE / total centred variance."""
        data = check_activations(activations)
        if data.shape[1] != self.n_muscles:
            raise SarError(f"data have {data.shape[1]} muscles, the basis {self.n_muscles}")
        residual = data - self.decode(self.encode(data))
        total = np.sum((data - data.mean(axis=0)) ** 2)
        return float(1.0 - np.sum(residual**2) / total) if total > 0 else 1.0

    def subset(self, indices: Any) -> SynergyBasis:
        """A basis of only the synergies ``indices`` (e.g. ``range(8)``: the first 8); the others are held
        at their mean (source value 0), as if the policy never used them."""
        idx = np.asarray(list(indices), dtype=np.int64)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= self.n_synergies or np.unique(idx).size != idx.size:
            raise SarError(
                f"indices must be distinct integers in [0, {self.n_synergies}); got {idx.tolist()}"
            )
        parent = self.info.get("synergy_indices", list(range(self.n_synergies)))
        return SynergyBasis(
            pca_mean=self.pca_mean,
            pca_components=self.pca_components,
            ica_mean=self.ica_mean,
            ica_mixing=self.ica_mixing[:, idx],
            ica_unmixing=self.ica_unmixing[idx],
            source_min=self.source_min[idx],
            source_max=self.source_max[idx],
            vaf=self.vaf,
            space=self.space,
            decoding=self.decoding,
            info={**self.info, "synergy_indices": [parent[i] for i in idx]},
        )

    # ------------------------------------------------------------------ files
    def header(self) -> dict[str, Any]:
        """The JSON header written with the arrays."""
        return {
            "kind": FILE_KIND,
            "format_version": FORMAT_VERSION,
            "n_synergies": self.n_synergies,
            "n_muscles": self.n_muscles,
            "space": self.space.value,
            "decoding": self.decoding.value,
            "vaf": self.explained_vaf,
            **self.info,
        }

    def save(self, path: str | Path) -> Path:
        """Write one ``.npz`` of arrays plus a JSON header (no pickles); returns the path."""
        arrays = {key: np.asarray(getattr(self, key)) for key in _ARRAYS}
        return write_npz(path, self.header(), arrays)

    @classmethod
    def load(cls, path: str | Path) -> SynergyBasis:
        """Read a file written by :meth:`save`; raises ``ValueError`` on a corrupt, truncated, incomplete
        or newer-format file."""
        header, arrays = read_npz(path, kind=FILE_KIND, max_version=FORMAT_VERSION, required=_ARRAYS)
        reserved = {"kind", "format_version", "n_synergies", "n_muscles", "space", "decoding", "vaf"}
        try:
            return cls(
                **{key: arrays[key].astype(np.float64, copy=False) for key in _ARRAYS},
                space=as_enum(Space, header.get("space"), "space"),
                decoding=as_enum(Decoding, header.get("decoding"), "decoding"),
                info={key: value for key, value in header.items() if key not in reserved},
            )
        except ValueError as exc:
            raise SarError(f"{path}: inconsistent synergy file ({exc})") from exc

    def equals(self, other: SynergyBasis) -> bool:
        """True when every array is bit-identical and the conventions agree."""
        return (
            self.space is other.space
            and self.decoding is other.decoding
            and all(np.array_equal(getattr(self, k), getattr(other, k)) for k in _ARRAYS)
        )


MAX_ROTATION_CONDITION = 1e6
"""FastICA's unmixing of PCA scores is a whitening (scale) times a rotation; the rotation's condition number
is 1 for a healthy fit (sources are uncorrelated), and this large only when the unmixing has collapsed."""
ICA_RETRIES = 3
"""Seeds tried after ``seed`` when FastICA's unmixing is near-singular, before the PCA-whitening fallback."""


@dataclass(frozen=True)
class _Ica:
    sources: np.ndarray
    mixing: np.ndarray
    unmixing: np.ndarray
    mean: np.ndarray
    iterations: int
    converged: bool
    seed: int | None
    fallback: str | None
    attempts: list[dict[str, Any]]


def rotation_condition(unmixing: np.ndarray, scores: np.ndarray) -> float:
    """Condition number of ``unmixing`` with the scores' scale taken out (``unmixing @ diag(std)``): 1 when
    the unmixing is a whitening times a rotation, huge when a source has collapsed onto others (the
    rank-19-of-20 unmixing MyoSuite 3.0.0's SAR module returns; issue 20)."""
    if not np.all(np.isfinite(unmixing)):
        return float("inf")
    return float(np.linalg.cond(unmixing * scores.std(axis=0)[None, :]))


def _fit_ica(
    scores: np.ndarray, n: int, whiten: str, seed: int, max_iter: int, tol: float, retries: int = ICA_RETRIES
) -> _Ica:
    """FastICA on the PCA scores, checked (:func:`rotation_condition`); a near-singular unmixing is
    refitted with the next seeds and, if all are, replaced by the whitened PCA scores themselves
    (``unmixing = diag(1 / std)``: exact, and spanning all ``n`` dimensions, but not independent)."""
    from sklearn.decomposition import FastICA
    from sklearn.exceptions import ConvergenceWarning

    attempts = []
    for attempt in range(retries + 1):
        ica = FastICA(n_components=n, whiten=whiten, random_state=seed + attempt, max_iter=max_iter, tol=tol)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            warnings.simplefilter("ignore", RuntimeWarning)  # overflow in a collapsing fit: judged below
            sources = ica.fit_transform(scores)
        converged = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
        condition = rotation_condition(ica.components_, scores)
        if condition <= MAX_ROTATION_CONDITION:
            return _Ica(
                sources, ica.mixing_, ica.components_, np.asarray(ica.mean_, dtype=np.float64),
                int(ica.n_iter_), converged, seed + attempt, None, attempts,
            )  # fmt: skip
        attempts.append(
            {"seed": seed + attempt, "rotation_condition": condition if np.isfinite(condition) else None,
             "converged": converged}
        )  # fmt: skip
    mean = scores.mean(axis=0)
    std = scores.std(axis=0)
    return _Ica(
        (scores - mean) / std, np.diag(std), np.diag(1.0 / std), mean, 0, True, None, "pca-whitening",
        attempts,
    )  # fmt: skip
