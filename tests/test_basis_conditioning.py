"""SynergyBasis.fit checks that FastICA's unmixing spans N dimensions (issue 20, item 7).

scikit-learn's FastICA whitens and then decorrelates its rotation symmetrically, so on data that pass the
fit's rank check its rotation is orthogonal: the constructions tried (a 20th direction 1e-5 to 1e-7 of
the others, 21 or 25 distinct frames repeated over 1,241) all gave rotation condition 1.00 for every
seed. The collapse MyoSuite 3.0.0's SAR module shows (an unmixing of rank 19 of 20) is therefore injected
here into a real FastICA's result, the way it would come back from a degenerate fit.
"""

from __future__ import annotations

import numpy as np
import pytest
import sklearn.decomposition
from sklearn.decomposition import FastICA

from sar.synergies import SynergyBasis, SynergyFitWarning, rotation_condition


def _near_rank_deficient(frames: int = 1241, muscles: int = 39, n: int = 20, eps: float = 1e-5):
    rng = np.random.default_rng(0)
    base = rng.laplace(size=(frames, n - 1)) @ rng.random((n - 1, muscles))
    return base + eps * rng.laplace(size=(frames, 1)) @ rng.random((1, muscles))


def _collapsing_ica(bad_seeds):
    class Collapsing(FastICA):
        """A real FastICA whose unmixing then loses a dimension (row 1 := row 0) for ``bad_seeds``."""

        def fit_transform(self, X, y=None):
            sources = super().fit_transform(X)
            if self.random_state not in bad_seeds:
                return sources
            self.components_ = self.components_.copy()
            self.components_[1] = self.components_[0] * (1 + 1e-15)
            self.mixing_ = np.linalg.pinv(self.components_)
            return (X - self.mean_) @ self.components_.T

    return Collapsing


def _spans_exactly(basis: SynergyBasis) -> None:
    z = np.random.default_rng(1).uniform(-1, 1, size=(200, basis.n_synergies))
    np.testing.assert_allclose(basis.encode(basis.decode(z)), z, atol=1e-8)
    spread = basis.decode(z) - basis.decode(np.zeros(basis.n_synergies))
    assert np.linalg.matrix_rank(spread) == basis.n_synergies


def test_an_honest_but_ill_scaled_fit_passes_the_check():
    data = _near_rank_deficient()
    basis = SynergyBasis.fit(data, 20, seed=0)
    assert basis.info["ica_fallback"] is None and basis.info["ica_attempts"] == []
    assert basis.info["unmixing_condition"] > 1e4  # the whitening's scale, not a collapse
    _spans_exactly(basis)


def test_a_collapsed_unmixing_is_refitted_with_the_next_seeds(monkeypatch):
    monkeypatch.setattr(sklearn.decomposition, "FastICA", _collapsing_ica({0, 1}))
    data = _near_rank_deficient(eps=1.0)
    basis = SynergyBasis.fit(data, 20, seed=0)
    assert basis.info["ica_seed"] == 2 and basis.info["ica_fallback"] is None
    assert [a["seed"] for a in basis.info["ica_attempts"]] == [0, 1]
    assert all((a["rotation_condition"] or np.inf) > 1e6 for a in basis.info["ica_attempts"])
    _spans_exactly(basis)


def test_when_every_seed_collapses_the_basis_falls_back_to_whitened_pca(monkeypatch, tmp_path):
    monkeypatch.setattr(sklearn.decomposition, "FastICA", _collapsing_ica(set(range(10))))
    data = _near_rank_deficient(eps=1.0)
    with pytest.warns(SynergyFitWarning, match="near-singular unmixing for seeds \\[0, 1, 2, 3\\]"):
        basis = SynergyBasis.fit(data, 20, seed=0)
    assert basis.info["ica_fallback"] == "pca-whitening" and basis.info["ica_seed"] is None
    _spans_exactly(basis)
    assert basis.reconstruction_vaf(data) == pytest.approx(basis.explained_vaf)  # the PCA projection
    again = SynergyBasis.load(basis.save(tmp_path / "b.npz"))
    assert again.equals(basis) and again.info["ica_fallback"] == "pca-whitening"


def test_rotation_condition_sees_a_lost_dimension_and_ignores_scale():
    rng = np.random.default_rng(0)
    scores = rng.standard_normal((500, 5)) * np.array([1e3, 1, 1e-2, 1e-3, 1e-4])
    q, _ = np.linalg.qr(rng.standard_normal((5, 5)))
    healthy = q / scores.std(axis=0)[None, :]
    assert rotation_condition(healthy, scores) == pytest.approx(1.0)
    collapsed = healthy.copy()
    collapsed[1] = collapsed[0]
    assert rotation_condition(collapsed, scores) > 1e12
