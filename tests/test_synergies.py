"""SynergyBasis on synthetic data whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import mixed_sources
from sar import SynergyBasis, n_for_vaf, vaf_curve
from sar.synergies import SynergyFitWarning


def test_vaf_reaches_099_at_true_rank_and_not_before(synthetic):
    data, _, _ = synthetic
    noisy = data + np.random.default_rng(1).normal(scale=1e-3, size=data.shape)
    vaf = vaf_curve(noisy)
    assert vaf.shape == (39,)
    assert np.all(np.diff(vaf) >= -1e-12)
    assert vaf[5] >= 0.99
    assert vaf[4] < 0.99
    assert n_for_vaf(vaf, 0.99) == 6


def test_basis_vaf_is_the_single_fit_curve(synthetic):
    data, _, _ = synthetic
    basis = SynergyBasis.fit(data, 6)
    np.testing.assert_allclose(basis.vaf, vaf_curve(data))
    assert basis.explained_vaf == pytest.approx(basis.vaf[5])


def test_ica_recovers_the_sources(synthetic):
    data, sources, _ = synthetic
    basis = SynergyBasis.fit(data, 6, seed=0)
    z = basis.encode(data)
    corr = np.abs(np.corrcoef(z.T, sources.T)[:6, 6:])
    # each recovered synergy matches exactly one true source
    assert np.all(corr.max(axis=1) > 0.99)
    assert sorted(corr.argmax(axis=1).tolist()) == list(range(6))


def test_decode_encode_round_trip_in_span(synthetic):
    data, _, _ = synthetic
    basis = SynergyBasis.fit(data, 6)
    np.testing.assert_allclose(basis.decode(basis.encode(data)), data, atol=1e-6)
    z = np.random.default_rng(2).uniform(-1, 1, (3, 5, 6))
    x = basis.decode(z)
    assert x.shape == (3, 5, 39)
    np.testing.assert_allclose(basis.encode(x), z, atol=1e-9)


def test_scaling_hits_minus_one_and_one_exactly(synthetic):
    data, _, _ = synthetic
    z = SynergyBasis.fit(data, 6).encode(data)
    np.testing.assert_allclose(z.min(axis=0), -1.0, atol=1e-9)
    np.testing.assert_allclose(z.max(axis=0), 1.0, atol=1e-9)


def test_synergies_ordered_by_variance_with_positive_peak(synthetic):
    data, _, _ = synthetic
    basis = SynergyBasis.fit(data, 6)
    patterns = basis.ica_mixing.T @ basis.pca_components
    share = (
        basis.encode(data).var(0) * ((basis.source_max - basis.source_min) / 2) ** 2 * (patterns**2).sum(1)
    )
    assert np.all(np.diff(share) <= 1e-9)
    peaks = patterns[np.arange(6), np.abs(patterns).argmax(1)]
    assert np.all(peaks > 0)


def test_same_seed_same_arrays_other_seed_same_span(synthetic):
    data, _, _ = synthetic
    a, b = SynergyBasis.fit(data, 6, seed=3), SynergyBasis.fit(data, 6, seed=3)
    assert a.equals(b)
    c = SynergyBasis.fit(data, 6, seed=4)
    np.testing.assert_allclose(c.decode(c.encode(data)), data, atol=1e-6)


def test_whitening_options_span_the_same_subspace(synthetic):
    data, _, _ = synthetic
    a = SynergyBasis.fit(data, 6, whiten="unit-variance")
    b = SynergyBasis.fit(data, 6, whiten="arbitrary-variance")
    assert a.info["whiten"] != b.info["whiten"]
    np.testing.assert_allclose(a.decode(a.encode(data)), b.decode(b.encode(data)), atol=1e-6)
    with pytest.raises(ValueError, match="whiten"):
        SynergyBasis.fit(data, 6, whiten="yes")  # type: ignore[arg-type]


def test_subset_keeps_first_synergies_and_holds_the_rest_at_their_mean(synthetic):
    data, _, _ = synthetic
    basis = SynergyBasis.fit(data, 6)
    first = basis.subset(range(3))
    assert first.n_synergies == 3 and first.n_muscles == 39
    z = basis.encode(data[:10])
    z_rest_at_mean = z.copy()
    mean_coord = 2 * (0 - basis.source_min) / (basis.source_max - basis.source_min) - 1
    z_rest_at_mean[:, 3:] = mean_coord[3:]
    np.testing.assert_allclose(first.decode(z[:, :3]), basis.decode(z_rest_at_mean), atol=1e-9)
    with pytest.raises(ValueError, match="distinct integers"):
        basis.subset([0, 0])


@pytest.mark.parametrize(
    ("data", "n", "match"),
    [
        (np.full((100, 39), np.nan), 5, "NaN or inf"),
        (np.vstack([np.ones((99, 39)), np.full((1, 39), np.inf)]), 5, "NaN or inf"),
        (np.random.default_rng(0).random((10, 39)), 20, "too few for 20 synergies"),
        (np.random.default_rng(0).random((100, 39)), 40, "larger than the number of muscles"),
        (np.random.default_rng(0).random(39), 5, "2-D array"),
        (np.random.default_rng(0).random((100, 39)), 0, "positive integer"),
        (np.random.default_rng(0).random((100, 39)), 2.5, "positive integer"),
    ],
)
def test_bad_input_raises_value_error(data, n, match):
    with pytest.raises(ValueError, match=match):
        SynergyBasis.fit(data, n)


def test_rank_deficient_data_is_refused(synthetic):
    data, _, _ = synthetic
    with pytest.raises(ValueError, match="rank 6"):
        SynergyBasis.fit(data, 8)


def test_misspelt_options_fail_loudly(synthetic):
    data, _, _ = synthetic
    with pytest.raises(ValueError, match="space must be one of"):
        SynergyBasis.fit(data, 6, space="activations")
    with pytest.raises(ValueError, match="decoding must be one of"):
        SynergyBasis.fit(data, 6, decoding="reverse")
    with pytest.raises(ValueError, match="use decoding='direct'"):
        SynergyBasis.fit(data, 6, space="action", decoding="inverse")
    assert SynergyBasis.fit(data, 6, space="action").decoding.value == "direct"


def test_wrong_width_z_and_x_are_refused(synthetic):
    data, _, _ = synthetic
    basis = SynergyBasis.fit(data, 6)
    with pytest.raises(ValueError, match="last dimension 6"):
        basis.decode(np.zeros(5))
    with pytest.raises(ValueError, match="last dimension 39"):
        basis.encode(np.zeros((2, 38)))


def test_non_converging_ica_warns_and_records_it():
    data = np.random.default_rng(0).normal(size=(300, 20))  # Gaussian: no independent directions
    with pytest.warns(SynergyFitWarning, match="did not converge"):
        basis = SynergyBasis.fit(data, 15, max_iter=5)
    assert basis.info["ica_converged"] is False
    assert basis.decode(basis.encode(data)).shape == data.shape


def test_reconstruction_vaf_matches_pca_vaf_on_fitting_data():
    data, _, _ = mixed_sources(k=6)
    noisy = data + np.random.default_rng(1).normal(scale=0.02, size=data.shape)
    basis = SynergyBasis.fit(noisy, 4)
    assert basis.reconstruction_vaf(noisy) == pytest.approx(basis.explained_vaf, abs=1e-9)
