"""`sar report` on the committed quick-run results (docs/results/), checked as files and in a real browser."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from conftest import open_in_browser
from sar.report.collect import find_experiments
from sar.report.page import build_report, titles


def test_finds_the_quick_experiments_by_their_layout(legacy_results):
    # humanoid-quick, reorient-quick(-realobjs), shadowhand-reorient-quick, shadowhand-transfer-quick
    experiments = find_experiments(legacy_results)
    humanoid, experiment, realobjs, shadow, transfer = experiments
    assert titles(experiments, legacy_results) == [  # two "reorient / quick": each named by its folder
        "humanoid / quick", "reorient / quick (reorient-quick)", "reorient / quick (reorient-quick-realobjs)",
        "shadowhand-reorient / quick", "shadowhand-transfer / quick",
    ]  # fmt: skip
    assert (humanoid.recipe, humanoid.preset, humanoid.seeds) == ("humanoid", "quick", [0])
    scores = {r["method"]: r["return"] for r in humanoid.rows}
    assert scores == pytest.approx({"sar": 3929.4, "e2e": 6558.07})  # as docs/results.md says
    assert (shadow.recipe, shadow.preset, shadow.seeds) == ("shadowhand-reorient", "quick", [0])
    assert {r["method"]: r["success_final"] for r in shadow.rows} == {"sar": 0.0, "e2e": 0.0}
    scores = {r["method"]: r["return"] for r in shadow.rows}
    assert scores == pytest.approx({"sar": -202.37, "e2e": -190.97})  # as docs/results.md says
    assert (transfer.recipe, transfer.preset, transfer.seeds) == ("shadowhand-transfer", "quick", [0])
    assert len(transfer.runs_of("transfer")) == 2 and len(transfer.rows) == 6
    scores = {(r["method"], r["trained_on"][9:], r["eval_env"][9:]): r["return"] for r in transfer.rows}
    assert scores == pytest.approx(  # as docs/results.md says
        {
            ("sar", "CapsuleRotateDense-v0", "CapsuleRotateDense-v0"): -170.4,
            ("e2e", "CapsuleRotateDense-v0", "CapsuleRotateDense-v0"): -158.98,
            ("sar", "CapsuleRotateDense-v0", "CylinderRotateDense-v0"): -190.34,
            ("e2e", "CapsuleRotateDense-v0", "CylinderRotateDense-v0"): -189.9,
            ("sar", "CylinderRotateDense-v0", "CylinderRotateDense-v0"): -180.67,
            ("e2e", "CylinderRotateDense-v0", "CylinderRotateDense-v0"): -175.55,
        }
    )
    assert (experiment.recipe, experiment.preset, experiment.seeds) == ("reorient", "quick", [0])
    assert {r.method for r in experiment.runs} == {"play", "sar", "e2e", "curr"}
    assert len(experiment.rows) == 9 and set(experiment.fits) == {0}
    sar = next(
        r for r in experiment.rows if r["method"] == "sar" and r["eval_env"] == "myoHandReorient100-v0"
    )
    assert sar["samples_total"] == 550_000  # play 250k + SAR-RL 300k, as docs/results.md says
    # an unstable episode counts as a failure (docs/results.md: 0.277 with the one unstable episode left out)
    assert sar["success_any"] == pytest.approx(0.276, abs=5e-4)
    assert sar["success_any_stable"] == pytest.approx(0.277, abs=5e-4) and sar["unstable_episodes"] == 1
    # the run with the real objects: zero-shot on them, and the few-shot runs (role "transfer")
    assert (realobjs.recipe, realobjs.preset) == ("reorient", "quick")
    assert {r.method for r in realobjs.runs} == {"play", "sar", "e2e"}
    assert len(realobjs.runs_of("transfer")) == 2 and len(realobjs.rows) == 2 * 4 + 2
    few = next(r for r in realobjs.rows if r["method"] == "sar" and r["samples_total"] == 350_000)
    assert few["eval_env"] == "sarHandReorientRealObjs-v0"
    assert few["success_any"] == pytest.approx(0.238, abs=5e-4)  # 7 unstable episodes counted as failures
    assert few["success_any_stable"] == pytest.approx(0.241, abs=5e-4)  # as docs/results.md's tables say


def test_a_new_report_removes_only_the_folders_its_predecessor_wrote(tmp_path):
    from sar.report.page import MANIFEST, _drop_previous

    (tmp_path / MANIFEST).write_text('{"folders": ["e0", "e1", "e2"]}')
    for name in ("e0", "e1", "e2"):
        (tmp_path / name / "sub").mkdir(parents=True)
    _drop_previous(tmp_path, keep=[tmp_path / "e1" / "sub", tmp_path])  # e1 holds an experiment's results
    assert [p.name for p in sorted(tmp_path.iterdir()) if p.is_dir()] == ["e1"]
    (tmp_path / MANIFEST).write_text("not json")
    _drop_previous(tmp_path, keep=[])  # not a report of ours: nothing removed
    assert (tmp_path / "e1").is_dir()


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory, legacy_results):
    out = tmp_path_factory.mktemp("report")
    (out / ".sar-report.json").write_text('{"folders": ["e0", "e7", "notes", "../x"]}')  # an older report
    for stale in (out / "e7" / "curves-gone.png", out / "e0" / "poses-0.png", out / "notes" / "keep.txt"):
        stale.parent.mkdir(parents=True, exist_ok=True)
        stale.write_text("stale")
    (out / "e9").mkdir()  # not the older report's: kept
    return build_report(legacy_results, out)


@pytest.mark.slow
def test_report_has_the_figures_table_configs_and_missing_pieces(quick_report):
    html = quick_report.read_text()
    out = quick_report.parent
    assert not (out / "e7").exists() and not (out / "e0" / "poses-0.png").exists()  # the older report's
    assert (out / "notes" / "keep.txt").is_file() and (out / "e9").is_dir()
    # e0: the humanoid (scored by return), with its two rollout videos
    for name in ("curves-Humanoid-v5", "zero-shot", "vaf", "aggregate", "contributions"):
        assert f'src="e0/{name}.png"' in html and (out / "e0" / f"{name}.png").stat().st_size > 10_000
    assert "sar sweep humanoid --preset quick --seeds 0 --methods sar,e2e" in html and "6558.07" in html
    assert "Final scores: mean over" in html  # the humanoid has no zero-shot envs: its bars say so
    folder = out / "e1"
    for name in ("curves-myoHandReorient100-v0", "zero-shot", "vaf", "aggregate"):
        assert (folder / f"{name}.png").stat().st_size > 10_000 and (folder / f"{name}.svg").is_file()
        assert f'src="e1/{name}.png"' in html
    assert 'src="e1/poses-0.png"' in html  # docs/results/reorient-quick/seed0/synergies/poses.png
    assert "sar run reorient --preset quick --methods sar,e2e,curr --seeds 0" in html
    assert "P(SAR-RL &gt; RL-E2E)" in html and "0.276" in html
    # the claims, then the ablation claims in a section of their own: none has runs here, so all untested
    claims, ablations = html.index('<section id="claims">'), html.index('<section id="ablation-claims">')
    assert claims < ablations and "contradicted (one seed)" in html[claims:ablations]
    assert "<b>Not tested yet</b>: SAR-RL at phi 0.66 beats SAR-RL at phi 0 (no SAR)" in html[ablations:]
    assert "<th>SAR-RL changed in one thing [95% CI]</th>" not in html  # no ablation row: no table of them
    assert html.count("<details>") == 3 + 4 + 5 + 3 + 5 and "sar train --config" in html  # one per run
    # each run's precision as its config.yaml records it: reorient-quick's fp32; the humanoid's say 'auto',
    # written before the resolved precision was recorded
    assert "RL-E2E, seed 0, 550,000 samples, fp32, finished" in html
    assert "play, seed 0, 100,000 samples, precision not recorded, finished" in html
    assert "Ablation: SAR-RL trained at each phi" in html and "Rollout videos" in html  # missing, listed
    assert "sar run reorient-phi --preset quick --seeds 0" in html
    for name in ("curves-sarHandReorientRealObjs-v0", "transfer", "contributions"):  # the real-object run
        assert f'src="e2/{name}.png"' in html
    # e3: the Shadow Hand's Reorient100, scored by success but with its dense return's curves beside it
    for name in ("curves-sarShadowReorient100Dense-v0", "curves-sarShadowReorient100Dense-v0-return", "vaf"):
        assert f'src="e3/{name}.png"' in html
    assert "Return of the dense reward" in html
    # e4: the Shadow Hand's transfer between geometries: zero-shot and trained on the cylinder
    for name in ("curves-sarShadowCylinderRotateDense-v0-return", "zero-shot", "transfer", "contributions"):
        assert f'src="e4/{name}.png"' in html


@pytest.mark.slow
@pytest.mark.browser
def test_report_opens_in_a_browser_without_errors(quick_report, tmp_path):
    moved = tmp_path / "moved"
    shutil.copytree(quick_report.parent, moved)  # relative links: the folder works wherever it is copied
    seen = open_in_browser(moved / "index.html")
    assert seen["errors"] == [] and seen["title"].startswith("SAR report")
    assert len(seen["images"]) == 5 + 5 + 7 + 6 + 9  # e0: 5; e1: 4 and the synergy poses; e2: 7; e3: 6; e4: 9
    assert all(i["w"] > 0 and i["h"] > 0 for i in seen["images"]), seen["images"]
    assert len(seen["videos"]) == 2 + 2 + 2 + 4  # e0: humanoid, e2: real objects, e3-e4: Shadow Hand
    assert all(v["ready"] >= 1 and not v["error"] for v in seen["videos"]), seen["videos"]


def test_a_figure_saved_again_from_the_same_data_is_the_same_bytes(tmp_path):
    """A remade report changes only the figures whose data changed: no date in the SVG, no random ids."""
    from sar.report.figures import pyplot, save_figure

    def draw(path):
        fig, ax = pyplot().subplots()
        ax.plot([0, 1, 2], [0.1, 0.4, 0.3], label="SAR-RL")
        ax.fill_between([0, 1, 2], [0.0, 0.3, 0.2], [0.2, 0.5, 0.4], alpha=0.3)  # a band: clipped paths
        ax.legend()
        return save_figure(fig, path)

    first, second = draw(tmp_path / "a" / "fig.png"), draw(tmp_path / "b" / "fig.png")
    assert first.read_bytes() == second.read_bytes()
    svg = first.with_suffix(".svg").read_bytes()
    assert svg == second.with_suffix(".svg").read_bytes() and b"<dc:date>" not in svg


def test_success_bars_show_the_final_step_beside_any_step(legacy_results, tmp_path):
    """The claims score Reorient100 at any step and at the final step; the bars show both, side by side."""
    import matplotlib

    from sar.evaluate import EvalResult
    from sar.report.figures import bars

    env = "myoHandReorient100-v0"
    evals = legacy_results / "reorient-quick" / "seed0"
    series = [
        (method, colour, [{env: EvalResult.load(evals / method / "eval" / f"{env}.json")}])
        for method, colour in (("sar", "tab:blue"), ("e2e", "tab:green"))
    ]
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # text as <text>, so the labels can be read back
        figure = bars(series, [env], tmp_path / "bars.png", title="t", key="k")
    svg = figure.path.with_suffix(".svg").read_text()
    panels = [svg.index("solved at any step"), svg.index("solved at the final step")]
    assert panels == sorted(panels)  # any step on the left, the final step on the right
    # docs/results.md: SAR-RL 0.276 at any step / 0.138 at the final step, RL-E2E 0.28 / 0.14
    for value in ("0.276", "0.280", "0.138", "0.140"):
        assert f">{value}<" in svg
    assert "right: at its final step" in figure.caption


def test_the_phi_figure_scores_each_phi_at_any_step_and_at_the_final_step(tmp_path):
    """SAR-RL trained at each phi (the main run at 0.66, a phi run beside it), both success measures, per
    seed; the figure is drawn from them. The phi run here is the committed seed-0 reference-decoding run
    moved into a phi folder with its phi set to 0, so that its scores differ from the main run's."""
    from sar.evaluate import EvalResult
    from sar.report.ablations import ablation_figures, phi_points

    source = Path(__file__).parent.parent / "docs" / "results" / "reorient-quick-campaign"
    if not (source / "seed0" / "ablations" / "decoding" / "direct" / "done.json").is_file():
        pytest.skip("the campaign's seed-0 decoding run is not in this checkout")
    root = tmp_path / "reorient-quick"
    root.mkdir()
    shutil.copy(source / "experiment.json", root / "experiment.json")
    for name in ("play", "synergies", "sar"):
        shutil.copytree(source / "seed0" / name, root / "seed0" / name)
    shutil.copytree(source / "seed1" / "sar", root / "seed1" / "sar")  # phi 0.66 only: left out of the points
    phi0 = root / "seed0" / "ablations" / "phi" / "phi-0"
    shutil.copytree(source / "seed0" / "ablations" / "decoding" / "direct", phi0)
    config = phi0 / "config.yaml"
    config.write_text(config.read_text().replace("phi: 0.66", "phi: 0.0"))
    env = "myoHandReorient100-v0"
    main, changed = (EvalResult.load(d / "eval" / f"{env}.json") for d in (root / "seed0" / "sar", phi0))
    experiment = next(e for e in find_experiments(tmp_path) if e.root == root)
    assert phi_points(experiment, env) == {
        "solved at any step": {0.0: [changed.success_any], 0.66: [main.success_any]},
        "solved at the final step": {0.0: [changed.success_final], 0.66: [main.success_final]},
    }
    figures, _ = ablation_figures(experiment, tmp_path / "out")
    assert "ablation-phi" in {f.key for f in figures} and (tmp_path / "out" / "ablation-phi.png").is_file()
