"""sar.synergy_match and `sar compare`: do two fits find the same synergies? Recordings of one known
generator must match each other and a second generator only at chance."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sar import ActivationSet, Probe, SynergyBasis
from sar.errors import SarError
from sar.synergy_match import match, muscles_vaf, span_vaf, split_half

pytestmark = pytest.mark.core  # needs only the core install (README, Install)

K, MUSCLES, FRAMES = 5, 30, 3000


def _mixing(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(K, MUSCLES)) * 0.1  # signed, as ICA's patterns are


def _recording(mixing: np.ndarray, seed: int) -> np.ndarray:
    """Independent non-Gaussian sources through ``mixing``: a play recording with known synergies."""
    rng = np.random.default_rng(seed)
    sources = np.stack(
        [rng.laplace(size=FRAMES), rng.uniform(-1, 1, FRAMES), rng.exponential(size=FRAMES) - 1.0,
         rng.laplace(size=FRAMES) ** 3, np.sign(rng.normal(size=FRAMES)) * rng.uniform(0.5, 1, FRAMES)],
        axis=1,
    )  # fmt: skip
    sources = (sources - sources.mean(0)) / sources.std(0)
    return sources @ mixing + 0.3 + rng.normal(scale=1e-3, size=(FRAMES, MUSCLES))


@pytest.fixture(scope="module")
def fits():
    one = _mixing(0)
    same = [SynergyBasis.fit(_recording(one, seed), K) for seed in (1, 2)]
    other = SynergyBasis.fit(_recording(_mixing(9), 3), K)
    return same, other


def test_two_recordings_of_one_generator_match_and_another_generator_only_at_chance(fits):
    (a, b), other = fits
    same = match(a, b)
    assert same.count_above(0.95) == K and same.span > 0.99
    assert sorted(j for _, j in same.pairs) == list(range(K))  # one to one
    apart = match(a, other)
    assert apart.count_above(0.9) == 0 and apart.mean < same.mean - 0.3
    assert 0.1 < apart.chance < apart.chance_high < same.mean  # random patterns are alike too, not at 0
    assert apart.span < apart.span_chance_high and same.span > same.span_chance_high
    assert match(a, other, seed=0) == apart and match(a, other, seed=1).chance != apart.chance  # seeded


def _fit(n: int, seed: int) -> SynergyBasis:
    """A fit of ``n`` synergies on ``n`` Laplace sources through a random mixing (seeded)."""
    rng = np.random.default_rng(seed)
    return SynergyBasis.fit(rng.laplace(size=(3000, n)) @ rng.normal(size=(n, MUSCLES)), n)


def test_the_spans_chance_level_is_that_of_random_subspaces_whatever_their_sizes():
    """The drawn chance against random subspaces drawn here independently of the code (Gaussian bases both
    sides), whose mean cos^2 is max(N_a, N_b) / M, for equal and unequal N."""
    from scipy.linalg import subspace_angles

    rng = np.random.default_rng(5)
    for n_a, n_b in ((5, 5), (3, 8)):
        drawn = [
            np.mean(
                np.cos(subspace_angles(rng.normal(size=(MUSCLES, n_a)), rng.normal(size=(MUSCLES, n_b)))) ** 2
            )
            for _ in range(400)
        ]
        assert np.mean(drawn) == pytest.approx(max(n_a, n_b) / MUSCLES, abs=0.02)
        m = match(_fit(n_a, 1), _fit(n_b, 2), draws=400)
        assert len(m.pairs) == min(n_a, n_b)
        assert m.span_chance == pytest.approx(np.median(drawn), abs=0.02)
        assert m.span_chance_high == pytest.approx(np.quantile(drawn, 0.95), abs=0.03)


def test_the_pairing_finds_a_reordered_subset_whatever_the_signs(fits):
    (a, _), _ = fits
    picked = a.subset([3, 1, 4])
    assert np.allclose(picked.patterns, a.patterns[[3, 1, 4]])
    m = match(picked, a)
    assert m.pairs == ((0, 3), (1, 1), (2, 4)) and min(m.similarity) == pytest.approx(1.0)
    assert m.span == pytest.approx(1.0)


def test_the_span_vaf_of_a_fits_own_data_is_its_reconstruction_vaf_and_the_null_keeps_the_muscles(fits):
    frames = _recording(_mixing(0), 1)
    (a, b), other = fits
    assert span_vaf(a, frames) == pytest.approx(a.reconstruction_vaf(frames), abs=1e-9)
    assert span_vaf(b, frames) > 0.99  # the other recording of one generator explains it
    assert span_vaf(other, frames) < 0.9
    # the null: the K most varying muscles span K axes, of which a K-synergy generator needs all 30
    assert muscles_vaf(frames, frames, K) < span_vaf(b, frames) - 0.3
    assert muscles_vaf(frames, frames, MUSCLES) == pytest.approx(1.0)
    loud = frames.copy()
    loud[:, 7] *= 50  # one muscle that varies far more than the others: the null takes it first
    assert muscles_vaf(loud, loud, 1) > 0.9
    with pytest.raises(SarError, match="30 muscles"):
        span_vaf(a, frames[:, :10])
    with pytest.raises(SarError, match="does not vary"):
        span_vaf(a, np.ones((50, MUSCLES)))


def test_dependent_patterns_add_no_direction_to_a_span(fits):
    """A basis whose patterns are not independent (rank 3 of 4) spans 3 directions, not 4."""
    (a, _), _ = fits
    frames = _recording(_mixing(0), 1)
    sub = a.subset(range(3))
    patterns = sub.patterns
    rank3 = type(
        "Basis", (), {"patterns": np.vstack([patterns, patterns[0] + patterns[1]]), "n_muscles": MUSCLES}
    )
    assert span_vaf(rank3, frames) == pytest.approx(span_vaf(sub, frames), abs=1e-9)


def test_bases_of_two_bodies_or_two_spaces_are_refused(fits):
    (a, _), _ = fits
    legs = SynergyBasis.fit(_recording(_mixing(0), 1)[:, :20], K)
    with pytest.raises(SarError, match="30 and 20 muscles"):
        match(a, legs)
    actions = SynergyBasis.fit(_recording(_mixing(0), 1), K, space="action")
    with pytest.raises(SarError, match="same kind"):
        match(a, actions)
    assert match(actions, actions).count_above(0.99) == K  # two action-space fits compare as well


def test_split_half_of_one_generators_episodes_finds_the_same_synergies():
    episodes = np.split(_recording(_mixing(0), 1), 30)
    half = split_half(episodes, K, draws=20)
    assert half.match.count_above(0.95) == K and half.vaf_across > 0.99 and half.warnings == ()
    with pytest.raises(SarError, match="at least 4 episodes"):
        split_half(episodes[:3], K)


def _folder(tmp_path, name: str, frames: np.ndarray):
    folder = tmp_path / name / "synergies"
    SynergyBasis.fit(frames, K).save(folder / "synergies.npz")
    episodes = 30
    ActivationSet(
        frames.astype(np.float32), np.zeros(episodes), np.full(episodes, FRAMES // episodes), "synthetic-v0",
        Probe.MUSCLE,
    ).save(folder / "activations.npz")  # fmt: skip
    return folder


def _sar(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sar.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_sar_compare_prints_the_pairings_the_vaf_table_and_the_split_halves(tmp_path):
    one, other = (
        _folder(tmp_path, "a", _recording(_mixing(0), 1)),
        _folder(tmp_path, "b", _recording(_mixing(9), 3)),
    )
    same = _folder(tmp_path, "c", _recording(_mixing(0), 2))
    out = tmp_path / "compare.json"
    done = _sar("compare", str(one), str(other), str(same), "--json", str(out), "--draws", "20")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == f"[1] {one}: {K} synergies x {MUSCLES} muscles"
    assert any(line.startswith("  [1] vs [3]: paired |cos| ") for line in lines), done.stdout
    assert any("VAF of each recording (rows) by each fit's span" in line for line in lines)
    assert any(line.startswith("...and by the N muscles that vary most") for line in lines)
    record = json.loads(out.read_text())
    spans, most = np.array(record["span_vaf"]), np.array(record["muscles_vaf"])  # rows: recordings
    assert spans.shape == most.shape == (3, 3) and spans[0, 2] > 0.99 and spans[0, 1] < spans[0, 0] - 0.1
    assert most[0, 2] < spans[0, 2] - 0.3  # one generator: its synergies, not its loudest muscles
    assert len(record["pairs"]) == 3 and len(record["split_half"]) == 3
    by_pair = {(p["a"], p["b"]): p for p in record["pairs"]}
    assert by_pair[0, 2]["mean"] > 0.99 and by_pair[0, 1]["mean"] < 0.5 and by_pair[0, 1]["span"] < 0.5
    halves = _sar("compare", str(one), str(one), "--draws", "20")  # one folder twice: its halves once
    assert halves.returncode == 0 and halves.stdout.count("  [1]: paired |cos|") == 1, halves.stdout
    alone = _sar("compare", str(one), "--draws", "20")  # one folder alone: its halves
    assert alone.returncode == 0 and "even and odd episodes" in alone.stdout and " vs " not in alone.stdout
    legs = tmp_path / "legs.npz"
    SynergyBasis.fit(_recording(_mixing(0), 1)[:, :20], K).save(legs)
    refused = _sar("compare", str(one), str(legs))
    assert refused.returncode == 2 and refused.stdout == "", refused.stdout  # refused before any line
    assert refused.stderr.strip().splitlines() == [
        f"sar: error: {legs} has 20 muscles (activation space) and {one} 30 (activation): "
        "compare fits of the same body and kind"
    ]
    empty = _sar("compare", str(one), str(tmp_path))
    assert empty.returncode == 2 and f"no synergies.npz in {tmp_path}" in empty.stderr
    npz = _sar("compare", str(one / "synergies.npz"))
    assert npz.returncode == 2 and "Traceback" not in npz.stderr
    assert npz.stderr.strip().splitlines() == [
        "sar: error: compare needs two or more bases, or one synergies/ folder with its activations.npz "
        "(its halves)"
    ]
