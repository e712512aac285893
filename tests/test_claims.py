"""The claims table (sar.report.claims): the verdict rule, and the claims measured on committed results."""

from __future__ import annotations

from pathlib import Path

import pytest

from sar.evaluate import EpisodeRecord, EvalResult
from sar.report.claims import CLAIMS, Comparison, as_markdown, claims_table, evaluate_claim, untested, verdict
from sar.report.collect import Experiment, RunRecord, find_experiments
from sar.report.stats import Estimate
from sar.runconfig import Method, TrainConfig

R100 = "myoHandReorient100-v0"
HEADLINE = next(c for c in CLAIMS if c.key == "reorient100-final")


def _comparison(direction: Estimate, value: float = 0.1) -> Comparison:
    return Comparison("e2e", Estimate(value, value - 0.05, value + 0.05, direction.n), direction, {})


def test_the_verdict_rule():
    strong = Estimate(0.8, 0.75, 0.85, 3)  # 3 seeds: the direction is P(SAR-RL run > baseline run)
    bounds = ((0.7, 1.0), (0.3, 0.8), (0.0, 0.2))
    better, undecided, worse = (Estimate(0.9, lo, hi, 3) for lo, hi in bounds)
    assert verdict(HEADLINE, strong, [_comparison(better)]) == "reproduced"
    assert verdict(HEADLINE, Estimate(0.5, 0.45, 0.55, 3), [_comparison(better)]) == (
        "direction reproduced, size not"  # SAR-RL better, but not above 70%
    )
    assert verdict(HEADLINE, strong, [_comparison(better), _comparison(undecided)]) == (
        "not reproduced at this budget"
    )
    assert verdict(HEADLINE, strong, [_comparison(better), _comparison(worse)]) == "contradicted"
    # one seed: the direction is a paired difference (neutral 0), and the verdict says "one seed"
    one = Estimate(0.8, 0.75, 0.85, 1)
    assert verdict(HEADLINE, one, [_comparison(Estimate(0.5, 0.4, 0.6, 1))]) == "reproduced (one seed)"
    assert verdict(HEADLINE, one, [_comparison(Estimate(0.1, -0.1, 0.3, 1))]) == (
        "not reproduced at this budget (one seed)"
    )


def _run(tmp: Path, seed: int, method: str, success: list[bool]) -> RunRecord:
    episodes = tuple(EpisodeRecord(1.0, 50, s, s, 0.0, False) for s in success)
    config = TrainConfig(R100, 100, Method(method), seed=seed, synergies="s.npz" if method == "sar" else None)
    result = EvalResult(R100, "success", 0, True, episodes)
    return RunRecord(tmp / f"seed{seed}" / method, config, "target", 0, [], {R100: result}, True)


def test_three_seeds_where_sar_rl_solves_reorient100_reproduce_the_headline(tmp_path):
    runs = []
    for seed, (sar, e2e) in enumerate([(85, 10), (80, 12), (90, 8)]):  # successes out of 100 episodes
        runs.append(_run(tmp_path, seed, "sar", [i < sar for i in range(100)]))
        runs.append(_run(tmp_path, seed, "e2e", [i < e2e for i in range(100)]))
    experiment = Experiment(tmp_path / "quick", "reorient", "quick", runs=runs)
    row = evaluate_claim(HEADLINE, experiment)
    assert row is not None and row.seeds == [0, 1, 2]
    assert row.sar.value == pytest.approx(0.85) and row.sar.n == 3
    (e2e,) = row.comparisons  # no RL+Curr runs here: that baseline is left out, not invented
    assert e2e.direction.value == 1.0 and e2e.direction.lo == 1.0  # every SAR-RL run beats every RL-E2E run
    assert row.verdict == "reproduced"
    assert "0.850 [" in row.cells()["sar"] and "per seed 0.850, 0.800, 0.900" in row.cells()["sar"]


def test_the_committed_results_in_the_claims_table(legacy_results):
    experiments = find_experiments(legacy_results)
    rows = claims_table(experiments)
    humanoid = next(r for r in rows if r.claim.key == "humanoid")
    # RL-E2E 6,558 vs SAR-RL 3,929 at 600k samples (docs/results.md): one seed, and the baseline better
    assert humanoid.sar.value == pytest.approx(3929.4, abs=0.1)
    assert humanoid.comparisons[0].estimate.value == pytest.approx(6558.1, abs=0.1)
    assert humanoid.verdict == "contradicted (one seed)"
    assert {r.claim.key for r in rows} >= {"reorient100-final", "zero-shot-id", "zero-shot-real", "humanoid"}
    assert {c.key for c in untested(rows)} == {"legs-flat", "legs-rough", "legs-transfer"}
    text = as_markdown(rows)
    assert "Verdict rule" in text and "Not tested yet" in text and "MyoLegs on flat ground" in text


def test_an_evaluation_of_one_repeated_episode_is_said_to_have_no_interval(tmp_path):
    import shutil

    # the campaign's legs runs: on myoLegWalk-v0 every reset is alike, so 50 deterministic episodes are one
    shutil.copytree(
        Path(__file__).parents[1] / "docs/results/locomotion-quick", tmp_path / "locomotion-quick"
    )
    rows = {r.claim.key: r for r in claims_table(find_experiments(tmp_path))}
    flat = [r for r in rows.values() if "flat" in r.claim.text]
    rough = [r for r in rows.values() if "rough" in r.claim.text and "zero-shot" in r.claim.text]
    assert flat and flat[0].verdict.endswith("so its interval is a point")
    assert rough and "interval is a point" not in rough[0].verdict  # 50 distinct rough-terrain episodes


def test_results_are_read_beside_a_live_run_that_rotates_its_checkpoints(tmp_path):
    import shutil

    shutil.copytree(
        Path(__file__).parents[1] / "docs/results/locomotion-quick", tmp_path / "locomotion-quick"
    )
    (before,) = find_experiments(tmp_path)
    # a run being written: its checkpoints (whatever they hold) are not results, and are not entered
    e2e = tmp_path / "locomotion-quick/seed0/e2e"
    for name in ("checkpoint", "checkpoint.1", "checkpoint.tmp"):
        (e2e / name).mkdir()
        shutil.copy(e2e / "config.yaml", e2e / name / "config.yaml")
    (after,) = find_experiments(tmp_path)
    assert [r.path for r in after.runs] == [r.path for r in before.runs]
    # a directory renamed away between being listed and being entered (Path.rglob raises there)
    from sar.files import walk_results

    seen = []
    for here, dirs, _ in walk_results(tmp_path):
        seen.append(here)
        if here == tmp_path / "locomotion-quick/seed0":
            shutil.rmtree(here / dirs[0])
    assert tmp_path / "locomotion-quick/seed0" in seen and not any("checkpoint" in p.name for p in seen)
