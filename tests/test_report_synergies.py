"""The report's "Synergies across seeds" figure (sar.report.figures): drawn from each seed's committed fit
and recording, and only for seeds that have both."""

from __future__ import annotations

import numpy as np

from sar import ActivationSet, Probe, SynergyBasis
from sar.report.collect import Experiment
from sar.report.figures import across_seeds_table, fitted_seeds, synergies_across_seeds


def _seed(root, seed: int, mixing_seed: int, recording: bool = True) -> None:
    rng = np.random.default_rng(seed)
    mixing = np.random.default_rng(mixing_seed).normal(size=(4, 12))
    frames = rng.laplace(size=(2000, 4)) @ mixing + 0.5
    folder = root / f"seed{seed}" / "synergies"
    SynergyBasis.fit(frames, 4).save(folder / "synergies.npz")
    if recording:
        ActivationSet(
            frames.astype(np.float32), np.zeros(20), np.full(20, 100), "synthetic-v0", Probe.MUSCLE
        ).save(folder / "activations.npz")


def test_the_figure_shows_each_seeds_recording_by_each_seeds_span(tmp_path):
    _seed(tmp_path, 0, mixing_seed=0)
    _seed(tmp_path, 1, mixing_seed=0)  # the same synergies, another recording
    _seed(tmp_path, 2, mixing_seed=7)  # synergies of its own
    _seed(tmp_path, 3, mixing_seed=0, recording=False)  # a fit without its recording: left out
    experiment = Experiment(tmp_path, "reorient", "quick", fits={k: {} for k in range(4)})
    seeds = fitted_seeds(experiment)
    assert [seed for seed, _ in seeds] == [0, 1, 2]
    spans, most = across_seeds_table(seeds)
    assert spans.shape == most.shape == (3, 3)
    assert spans[0, 1] > 0.99 and spans[1, 0] > 0.99  # one generator: each span explains the other
    assert spans[0, 2] < 0.9 and spans[2, 0] < 0.9 and spans[2, 2] > 0.99  # its own: only itself
    assert np.all(most < spans.diagonal()[:, None])  # 4 loudest of 12 muscles: below any own fit
    figure = synergies_across_seeds(experiment, seeds, tmp_path / "out" / "across.png")
    assert figure.path.is_file() and figure.path.with_suffix(".svg").is_file()
    assert "3 seeds" in (tmp_path / "out" / "across.svg").read_text() and "varying most" in figure.caption
