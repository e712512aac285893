"""Ablation recipes: the random representation, derived bases, and plans (no training here)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import mixed_sources
from sar import SynergyBasis
from sar.activations import ActivationSet, Probe
from sar.experiments.ablations import ABLATIONS, BasisPhase, plan_ablation
from sar.experiments.phases import EvalPhase, TrainPhase


def test_random_basis_has_the_shapes_and_scaling_but_not_the_structure():
    data, _, _ = mixed_sources(k=6, frames=3000)
    random = SynergyBasis.random(data, 6, seed=3)
    fitted = SynergyBasis.fit(data, 6, seed=3)
    assert random.pca_components.shape == fitted.pca_components.shape == (6, 39)
    np.testing.assert_allclose(random.pca_components @ random.pca_components.T, np.eye(6), atol=1e-12)
    z = random.encode(data)  # min-max scaled like SAR: each coordinate spans exactly [-1, 1] on the data
    np.testing.assert_allclose(z.min(axis=0), -1.0, atol=1e-9)
    np.testing.assert_allclose(z.max(axis=0), 1.0, atol=1e-9)
    np.testing.assert_allclose(random.decode(random.encode(random.decode(z))), random.decode(z), atol=1e-8)
    # six random directions of 39 capture far less of six-source data than the fitted six (VAF ~1)
    assert fitted.explained_vaf > 0.99 and random.explained_vaf < 0.6
    assert random.reconstruction_vaf(data) == pytest.approx(random.explained_vaf, abs=1e-6)
    again = SynergyBasis.random(data, 6, seed=3)
    assert again.equals(random) and not SynergyBasis.random(data, 6, seed=4).equals(random)
    with pytest.raises(ValueError, match="n_synergies"):
        SynergyBasis.random(data, 40)


@pytest.mark.parametrize("variant", ["first", "last", "random"])
def test_basis_phase_derives_from_the_recorded_play(tmp_path, variant):
    data, _, _ = mixed_sources(k=6, frames=3000)
    lengths = np.full(30, 100)
    frames = (data + np.random.default_rng(0).normal(scale=0.01, size=data.shape)).astype(np.float32)
    ActivationSet(frames, np.zeros(30), lengths, "synthetic", Probe.MUSCLE).save(tmp_path / "activations.npz")
    phase = BasisPhase(tmp_path, tmp_path / variant, variant, 3, seed=0)
    assert not phase.done()
    phase.run()
    assert phase.done()
    basis = SynergyBasis.load(tmp_path / variant / "synergies.npz")
    info = json.loads((tmp_path / variant / "basis.json").read_text())
    assert basis.n_synergies == 3 and info["variant"] == variant
    if variant == "random":  # its own 3 directions: the fit's VAF is its own
        assert info["vaf"] == pytest.approx(basis.reconstruction_vaf(frames), abs=1e-6)
        assert "vaf_of_fit" not in info
    else:  # 3 of a fit of 6 span less than the 6: basis.json says both, each for what it is
        assert info["vaf"] == pytest.approx(basis.reconstruction_vaf(frames))
        assert (
            info["vaf_of_fit"] == pytest.approx(basis.explained_vaf)
            and info["vaf"] < info["vaf_of_fit"] - 0.05
        )
    if variant != "random":
        full = SynergyBasis.fit(frames, 6, seed=0)
        expected = list(range(3)) if variant == "first" else list(range(3, 6))
        assert info["indices"] == expected == basis.info["synergy_indices"]
        # each kept synergy moves the muscles exactly as the same synergy of the larger fit
        steps = basis.decode(np.eye(3)) - basis.decode(np.zeros(3))
        np.testing.assert_allclose(
            steps, full.decode(np.eye(6)[expected]) - full.decode(np.zeros(6)), atol=1e-5
        )


def test_plans_reuse_the_experiment_and_add_only_their_own_runs(tmp_path):
    main = {p.key for p in plan_ablation(ABLATIONS["reorient-decoding"], "smoke", [0], tmp_path)[:4]}
    assert {k.name for k in main} == {"play", "synergies", "sar", "eval"}
    phi = plan_ablation(ABLATIONS["reorient-phi"], "smoke", [0, 1], tmp_path)
    trained = [p for p in phi if isinstance(p, TrainPhase) and "ablations" in p.key.parts]
    assert sorted({p.config.phi for p in trained}) == [0.0, 0.2, 0.4, 0.8, 1.0]  # 0.66 is the main run
    assert len(trained) == 10 and all(p.config.steps == 600 for p in trained)
    posthoc = [p for p in plan_ablation(ABLATIONS["reorient-phi-posthoc"], "smoke", [0], tmp_path)
               if isinstance(p, EvalPhase) and p.phi is not None]  # fmt: skip
    assert len(posthoc) == 5 and {p.run_dir.name for p in posthoc} == {"sar"}
    assert posthoc[0].output("myoHandReorientID-v0").parent.name == "phi-0"
    decoding = plan_ablation(ABLATIONS["reorient-decoding"], "smoke", [0], tmp_path)
    (direct,) = [p for p in decoding if isinstance(p, TrainPhase) and p.config.decoding]
    assert direct.config.decoding == "direct" and direct.key.parts[-2:] == ("decoding", "direct")
