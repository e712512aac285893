"""Synergy and activation files: one .npz of arrays plus a JSON header, and clear errors on bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import mixed_sources
from sar import ActivationSet, Probe, SynergyBasis

pytestmark = pytest.mark.core  # needs only the core install (README, Install)


@pytest.fixture(scope="module")
def basis() -> SynergyBasis:
    return SynergyBasis.fit(mixed_sources()[0], 6, seed=1, source={"env_id": "synthetic"})


def test_round_trip_is_bit_exact(basis, tmp_path):
    path = basis.save(tmp_path / "syn.npz")
    loaded = SynergyBasis.load(path)
    assert loaded.equals(basis)
    z = np.random.default_rng(0).uniform(-1, 1, (4, 6))
    np.testing.assert_array_equal(loaded.decode(z), basis.decode(z))
    assert loaded.info["source"] == {"env_id": "synthetic"}
    assert loaded.info["fit_seed"] == 1


def test_file_holds_only_arrays_and_a_json_header(basis, tmp_path):
    path = basis.save(tmp_path / "syn.npz")
    with np.load(path, allow_pickle=False) as data:  # would raise on any pickled entry
        header = json.loads(str(data["header_json"]))
        assert all(data[key].dtype != object for key in data.files)
    for key in (
        "format_version",
        "n_synergies",
        "space",
        "decoding",
        "n_muscles",
        "vaf",
        "fit_seed",
        "source",
    ):
        assert key in header
    assert header["n_synergies"] == 6 and header["n_muscles"] == 39


def _rewrite(path, out, header_update=None, drop=()):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k not in drop}
    header = json.loads(str(arrays["header_json"]))
    header.update(header_update or {})
    arrays["header_json"] = np.array(json.dumps(header))
    np.savez(out, **arrays)
    return out


def test_newer_format_is_refused(basis, tmp_path):
    path = _rewrite(basis.save(tmp_path / "a.npz"), tmp_path / "b.npz", {"format_version": 99})
    with pytest.raises(ValueError, match="format version 99 is newer"):
        SynergyBasis.load(path)


def test_missing_arrays_are_named(basis, tmp_path):
    path = _rewrite(basis.save(tmp_path / "a.npz"), tmp_path / "b.npz", drop=("ica_mixing",))
    with pytest.raises(ValueError, match="missing arrays ica_mixing"):
        SynergyBasis.load(path)


def test_truncated_and_corrupt_files(basis, tmp_path):
    path = basis.save(tmp_path / "a.npz")
    blob = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        SynergyBasis.load(tmp_path / "cut.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="truncated or corrupt"):
        SynergyBasis.load(tmp_path / "junk.npz")
    with pytest.raises(ValueError, match="no such file"):
        SynergyBasis.load(tmp_path / "absent.npz")


def test_other_kinds_and_plain_npz_are_refused(basis, tmp_path):
    np.savez(tmp_path / "plain.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a sar synergy-basis file"):
        SynergyBasis.load(tmp_path / "plain.npz")
    acts = ActivationSet(np.zeros((4, 39), np.float32), np.zeros(2), np.array([2, 2]), "x", Probe.MUSCLE)
    acts.save(tmp_path / "acts.npz")
    with pytest.raises(ValueError, match="is a sar 'activations' file, expected 'synergy-basis'"):
        SynergyBasis.load(tmp_path / "acts.npz")


def test_pickled_objects_are_refused(tmp_path):
    np.savez(tmp_path / "p.npz", header_json=np.array([{"kind": "synergy-basis"}], dtype=object))
    with pytest.raises(ValueError, match="pickled objects"):
        SynergyBasis.load(tmp_path / "p.npz")


def test_inconsistent_shapes_are_refused(basis, tmp_path):
    path = basis.save(tmp_path / "a.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["pca_mean"] = arrays["pca_mean"][:10]
    np.savez(tmp_path / "b.npz", **arrays)
    with pytest.raises(ValueError, match="inconsistent synergy file"):
        SynergyBasis.load(tmp_path / "b.npz")


def test_activation_set_round_trip(tmp_path):
    frames = np.random.default_rng(0).random((7, 5)).astype(np.float32)
    acts = ActivationSet(frames, np.array([1.0, 2.0]), np.array([3, 4]), "env-v0", Probe.ACTION, {"seed": 3})
    loaded = ActivationSet.load(acts.save(tmp_path / "a.npz"))
    np.testing.assert_array_equal(loaded.frames, frames)
    assert loaded.probe is Probe.ACTION and loaded.env_id == "env-v0" and loaded.info["seed"] == 3
    assert [len(e) for e in loaded.episodes()] == [3, 4]
    with pytest.raises(ValueError, match="sum to 5, not 7"):
        ActivationSet(frames, np.zeros(2), np.array([2, 3]), "env-v0", Probe.ACTION)
