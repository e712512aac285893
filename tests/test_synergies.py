"""SynergyBasis on synthetic data whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import subspace_angles

from conftest import mixed_sources
from sar import SynergyBasis, n_for_vaf, vaf_curve
from sar.synergies import SynergyFitWarning

pytestmark = pytest.mark.core  # needs only the core install (README, Install)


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


def _directions(basis: SynergyBasis) -> np.ndarray:
    """The columns of the affine decode map, as rows (N x M): decode(e_k) - decode(0)."""
    n = basis.n_synergies
    return basis.decode(np.eye(n)) - basis.decode(np.zeros(n))


def _largest_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Largest principal angle, in degrees, between the row spaces of ``a`` and ``b``."""
    return float(np.degrees(subspace_angles(a.T, b.T)).max())


def _principal_subspace(data: np.ndarray, n: int) -> np.ndarray:
    """The top-``n`` principal directions (rows), from an SVD of the centred data (not sklearn's PCA)."""
    return np.linalg.svd(data - data.mean(axis=0), full_matrices=False)[2][:n]


@pytest.fixture(scope="module")
def noisy(synthetic):
    """The synthetic data plus small noise: full rank (39), so no 6-D subspace holds them exactly and only
    the top-6 principal subspace is the right span."""
    data, _, _ = synthetic
    return data + np.random.default_rng(5).normal(scale=0.02, size=data.shape)


def test_synergies_ordered_by_variance_with_positive_peak():
    # Known answer: six unit-variance sources scaled by known, clearly different standard deviations and
    # mixed by unit-norm muscle patterns, each with one dominant muscle of known sign. The variance a source
    # accounts for is std**2 * |pattern|**2 = std**2, so the fit must list the sources by decreasing std
    # (sources 4, 2, 5, 0, 3, 1) and give each synergy the sign that makes its dominant muscle positive.
    _, sources, _ = mixed_sources(k=6, seed=11)
    std = np.array([3.0, 1.0, 5.0, 2.0, 6.0, 4.0])
    expected = [4, 2, 5, 0, 3, 1]
    peak_muscle = np.array([3, 10, 17, 24, 31, 38])
    peak_sign = np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0])
    patterns = np.random.default_rng(12).uniform(-0.3, 0.3, (6, 39))
    patterns[np.arange(6), peak_muscle] = 3.0 * peak_sign
    patterns /= np.linalg.norm(patterns, axis=1, keepdims=True)
    data = (sources * std) @ patterns + 0.4

    basis = SynergyBasis.fit(data, 6)
    decoded = _directions(basis)  # row k: the muscle pattern synergy k adds (times a positive factor)
    z = basis.encode(data)
    for k, i in enumerate(expected):
        upright = peak_sign[i] * patterns[i]  # the true pattern, dominant muscle positive
        cosine = decoded[k] @ upright / np.linalg.norm(decoded[k])
        assert cosine > 0.99, (k, i, cosine)
        assert np.argmax(np.abs(decoded[k])) == peak_muscle[i] and decoded[k, peak_muscle[i]] > 0
        assert np.corrcoef(z[:, k], peak_sign[i] * sources[:, i])[0, 1] > 0.99


def test_same_seed_same_arrays_other_seed_same_span(noisy):
    a, b = SynergyBasis.fit(noisy, 6, seed=3), SynergyBasis.fit(noisy, 6, seed=3)
    assert a.equals(b)
    c = SynergyBasis.fit(noisy, 6, seed=4)
    assert not a.equals(c)  # another seed: another ICA run
    assert a.reconstruction_vaf(noisy) < 0.999  # the data are not in any 6-D span
    top, mean = _principal_subspace(noisy, 6), noisy.mean(axis=0)
    for basis in (a, c):
        # the decode map's columns span the top-6 principal subspace, and its offset lies on the affine
        # subspace through the data mean
        assert _largest_angle(_directions(basis), top) < 1e-6
        offset = basis.decode(np.zeros(6)) - mean
        np.testing.assert_allclose(offset - (offset @ top.T) @ top, 0.0, atol=1e-9)
    assert _largest_angle(_directions(a), _directions(c)) < 1e-6


def test_whitening_options_span_the_same_subspace(noisy):
    a = SynergyBasis.fit(noisy, 6, whiten="unit-variance")
    b = SynergyBasis.fit(noisy, 6, whiten="arbitrary-variance")
    assert a.info["whiten"] != b.info["whiten"]
    assert _largest_angle(_directions(a), _directions(b)) < 1e-6
    assert _largest_angle(_directions(a), _principal_subspace(noisy, 6)) < 1e-6
    # min-max scaling makes the two one map (fit's docstring); the data are off the span, so equal
    # reconstructions are a property of the two fits, not of the data
    z = np.random.default_rng(3).uniform(-1, 1, (50, 6))
    np.testing.assert_allclose(b.decode(z), a.decode(z), atol=1e-6)
    reconstructed = a.decode(a.encode(noisy))
    assert np.abs(reconstructed - noisy).max() > 0.05
    np.testing.assert_allclose(b.decode(b.encode(noisy)), reconstructed, atol=1e-6)
    with pytest.raises(ValueError, match="whiten"):
        SynergyBasis.fit(noisy, 6, whiten="yes")  # type: ignore[arg-type]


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
