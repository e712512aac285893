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
from sar.synergy_match import match, random_span_vaf, span_vaf, split_half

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
    assert 0.1 < apart.chance < apart.mean + 0.2  # random patterns are alike by chance too, not at 0
    assert apart.span_chance == pytest.approx(K / MUSCLES)
    assert match(a, other, seed=0).chance == apart.chance  # seeded


def test_the_pairing_finds_a_reordered_subset_whatever_the_signs(fits):
    (a, _), _ = fits
    picked = a.subset([3, 1, 4])
    assert np.allclose(picked.patterns, a.patterns[[3, 1, 4]])
    m = match(picked, a)
    assert m.pairs == ((0, 3), (1, 1), (2, 4)) and min(m.similarity) == pytest.approx(1.0)
    assert m.span == pytest.approx(1.0) and m.span_chance == pytest.approx(K / MUSCLES)  # max(3, 5) / M


def test_the_span_vaf_of_a_fits_own_data_is_its_reconstruction_vaf_and_random_is_lower(fits):
    frames = _recording(_mixing(0), 1)
    (a, b), other = fits
    assert span_vaf(a, frames) == pytest.approx(a.reconstruction_vaf(frames), abs=1e-9)
    assert span_vaf(b, frames) > 0.99  # the other recording of one generator explains it
    chance = random_span_vaf(frames, K, draws=50)
    assert span_vaf(other, frames) < 0.9 and chance < 0.5
    with pytest.raises(SarError, match="30 muscles"):
        span_vaf(a, frames[:, :10])


def test_bases_of_two_bodies_or_two_spaces_are_refused(fits):
    (a, _), _ = fits
    legs = SynergyBasis.fit(_recording(_mixing(0), 1)[:, :20], K)
    with pytest.raises(SarError, match="30 and 20 muscles"):
        match(a, legs)
    actions = SynergyBasis.fit(_recording(_mixing(0), 1), K, space="action")
    with pytest.raises(SarError, match="same kind"):
        match(a, actions)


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
    record = json.loads(out.read_text())
    table = np.array(record["span_vaf"])  # rows: recordings; columns: the three fits, then random
    assert table.shape == (3, 4) and table[0, 2] > 0.99 and table[0, 1] < table[0, 0] - 0.1
    assert len(record["pairs"]) == 3 and len(record["split_half"]) == 3
    by_pair = {(p["a"], p["b"]): p for p in record["pairs"]}
    assert by_pair[0, 2]["mean"] > 0.99 and by_pair[0, 1]["mean"] < 0.5 and by_pair[0, 1]["span"] < 0.5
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
    alone = _sar("compare", str(one))
    assert alone.returncode == 2 and "Traceback" not in alone.stderr
    assert alone.stderr.strip().splitlines() == ["sar: error: compare needs two or more bases; got 1"]
