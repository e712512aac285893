"""Two learners at one budget (sar.report.learners): which folders pair, the rule per method, and the table
in `sar claims` and on the report page."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sar.agents import Precision
from sar.cli import app
from sar.evaluate import EpisodeRecord, EvalResult
from sar.report.claims import CLAIMS
from sar.report.collect import Experiment, RunRecord
from sar.report.learners import as_markdown, compare_method, learner_pairs, learner_rows, measures
from sar.runconfig import Method, TrainConfig

R100 = "myoHandReorient100-v0"
FINAL = next(c for c in CLAIMS if c.key == "reorient100-final")


def _run(
    root: Path, seed: int, method: str, successes: int, episode_seed: int | None = None, n: int = 100
) -> RunRecord:
    extra = {"sar": {"synergies": "s.npz"}, "curr": {"init_from": "play"}}.get(method, {})
    config = TrainConfig(R100, 100, Method(method), seed=seed, **extra)
    episodes = tuple(EpisodeRecord(1.0, 50, i < successes, i < successes, 0.0, False) for i in range(n))
    result = EvalResult(R100, "success", seed if episode_seed is None else episode_seed, True, episodes)
    return RunRecord(root / f"seed{seed}" / method, config, "target", 0, [], {R100: result}, True)


def _folder(root: Path, preset: str, successes: dict[int, int], **kwargs) -> Experiment:
    runs = [
        _run(root, seed, "sar", n, kwargs.get(f"episodes{seed}"), kwargs.get(f"count{seed}", 100))
        for seed, n in successes.items()
    ]
    return Experiment(root, "reorient", preset, runs=runs, superseded_by=kwargs.get("superseded_by"))


def test_folders_of_equal_budgets_and_other_learners_pair_with_sac_first(tmp_path):
    quick = _folder(tmp_path / "q", "quick", {0: 10})
    fast = _folder(tmp_path / "f", "fast", {0: 10})
    samples = _folder(tmp_path / "p", "paper-samples", {0: 10})  # SAC too, at other budgets: no pair
    old = _folder(tmp_path / "old", "quick", {0: 10}, superseded_by="q")
    assert learner_pairs([old, fast]) == []  # a superseded folder is not compared
    walk = Experiment(tmp_path / "w", "locomotion", "fast", runs=[])  # another recipe: no pair with quick
    pairs = learner_pairs([fast, samples, old, quick, walk])
    assert [(a.root.name, b.root.name) for a, b in pairs] == [("q", "f")]
    assert [m.key for m in measures("reorient")] == [
        "reorient100-final", "reorient100-any", "zero-shot-id", "zero-shot-ood", "zero-shot-real",
    ]  # fmt: skip
    assert learner_rows([quick, samples]) == ([], []) and as_markdown([], []) == ""


def test_three_seeds_where_every_crossq_run_wins_are_better_with_crossq(tmp_path):
    quick = _folder(tmp_path / "quick", "quick", {0: 10, 1: 12, 2: 8})
    fast = _folder(tmp_path / "fast", "fast", {0: 30, 1: 25, 2: 35})
    row = compare_method((quick, fast), FINAL, "sar")
    assert row is not None and row.seeds == [0, 1, 2]
    assert row.learners == ("SAC (quick)", "CrossQ (fast)")
    assert row.first.value == pytest.approx(0.10) and row.second.value == pytest.approx(0.30)
    assert row.comparison.direction.lo == 1.0 and row.comparison.p_value == pytest.approx(0.05)
    assert row.verdict == "better with CrossQ (fast)"
    cells = row.cells()
    assert (
        cells["first"].startswith("SAC (quick) 0.100 [") and "per seed 0.100, 0.120, 0.080" in cells["first"]
    )
    assert (
        "per seed 0.300, 0.250, 0.350" in cells["second"]
        and "Mann-Whitney p (B above A) 0.05" in cells["direction"]
    )
    assert row.precisions == "fp32 vs fp32" and cells["precision"] == "precision fp32 vs fp32"
    # a side whose runs trained in another precision, or in two: the row names them
    bf16 = replace(fast.runs[0].config, agent=replace(fast.runs[0].config.agent, precision=Precision.BF16))
    mixed = replace(fast, runs=[replace(fast.runs[0], config=bf16), *fast.runs[1:]])
    assert compare_method((quick, mixed), FINAL, "sar").precisions == "fp32 vs bf16+fp32"
    # the other way round, CrossQ losing every pair, is worse; a tie of every run is undecided
    assert compare_method((fast, quick), FINAL, "sar").verdict == "worse with SAC (quick)"
    same = compare_method((quick, _folder(tmp_path / "same", "fast", {0: 10, 1: 12, 2: 8})), FINAL, "sar")
    assert same.verdict == "undecided"


def test_two_seeds_one_seed_and_a_seed_one_side_lacks(tmp_path):
    quick = _folder(tmp_path / "quick", "quick", {0: 10, 1: 12, 2: 8})
    two = compare_method((quick, _folder(tmp_path / "two", "fast", {0: 30, 1: 25})), FINAL, "sar")
    assert two.seeds == [0, 1] and two.verdict.startswith("no verdict yet: 2 seeds")
    assert "left out, as the other side lacks them: SAC (quick)'s seed 2" in two.verdict
    # one seed on the same 100 episodes: the paired difference (CrossQ's 30 successes include SAC's 10)
    one = compare_method((quick, _folder(tmp_path / "one", "fast", {0: 30})), FINAL, "sar")
    assert one.comparison.direction.value == pytest.approx(0.2) and one.comparison.direction.n == 1
    assert one.verdict.startswith("better with CrossQ (fast); one seed")
    assert one.cells()["direction"] == "B - A 0.200 [0.120, 0.280] over episodes"
    # one seed evaluated on another episode set, or on fewer episodes, cannot be paired
    for changed in ({"episodes0": 99}, {"count0": 80}):
        other = compare_method((quick, _folder(tmp_path / "other", "fast", {0: 30}, **changed)), FINAL, "sar")
        assert other.verdict.startswith("no verdict: one seed, evaluated on different episodes")
        assert other.cells()["direction"] == "none: not the same episodes"
        assert other.first.value == pytest.approx(0.10)
        assert other.second.value == pytest.approx(30 / changed.get("count0", 100))


def test_methods_without_a_common_finished_seed_are_listed_as_not_compared_yet(tmp_path):
    quick = _folder(tmp_path / "quick", "quick", {0: 10, 1: 12, 2: 8})
    fast = _folder(tmp_path / "fast", "fast", {0: 30, 1: 25, 2: 35})
    quick.runs.append(_run(tmp_path / "quick", 0, "e2e", 5))  # RL-E2E only on the SAC side
    rows, waiting = learner_rows([quick, fast])
    assert {(r.measure, r.method) for r in rows} == {
        (f"{R100}, success at the final step", "sar"),
        (f"{R100}, success at any step", "sar"),
    }  # the zero-shot measures have no evaluations here
    zero_shot = "; ".join(
        f"{env}, success at the final step"
        for env in ("myoHandReorientID-v0", "myoHandReorientOOD-v0", "sarHandReorientRealObjs-v0")
    )
    assert waiting == [
        f"quick vs fast: SAR-RL on {zero_shot}",
        "quick vs fast: RL-E2E on every measure",
        "quick vs fast: RL+Curr on every measure",
    ]
    text = as_markdown(rows, waiting)
    assert text.index("| measure | method |") < text.index("Not compared yet")
    assert "\n- quick vs fast: RL-E2E on every measure\n" in text
    assert "| better with CrossQ (fast) |" in text


@pytest.fixture(scope="module")
def two_learners(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The committed `reorient` folder made with SAC, and a copy of it labelled the `fast` preset without its
    few-shot runs (as item 7 has none): its runs equal SAC's, so every comparison is a tie."""
    source = Path(__file__).parent.parent / "docs" / "results" / "reorient-quick-campaign"
    if not source.is_dir():
        pytest.skip("docs/results/ not in this checkout")
    root = tmp_path_factory.mktemp("learners")
    shutil.copytree(source, root / "sac", ignore=shutil.ignore_patterns("ablations"))
    shutil.copytree(
        source, root / "crossq", ignore=shutil.ignore_patterns("ablations", "transfer", "synergies-*")
    )
    meta = root / "crossq" / "experiment.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "preset": "fast"}))
    return root


def test_sar_claims_and_the_report_page_show_the_learners_table(two_learners, tmp_path):
    result = CliRunner().invoke(app, ["claims", str(two_learners)])
    assert result.exit_code == 0, result.output
    text = result.output
    assert text.index("The ablations") < text.index("The learners (campaign item 7")
    lines = [line for line in text.splitlines() if line.startswith(f"| {R100}, success at the final step |")]
    assert len(lines) == 3  # SAR-RL, RL+Curr and RL-E2E, each on its three seeds
    assert all("sac vs crossq" in line and "| undecided |" in line for line in lines)
    # every row counts the runs its numbers come from (550k from the start of play), not the few-shot runs
    # on the real objects that SAC's folder has and CrossQ's lacks
    rows = [line for line in text.splitlines() if "| sac vs crossq:" in line]
    assert len(rows) == 3 * 5 and all(
        "sac vs crossq: 550,000 samples (seeds 0, 1, 2); precision fp32 vs fp32" in r for r in rows
    )
    from sar.report.page import build_report

    page = build_report(two_learners, tmp_path / "page").read_text()
    assert "Two learners, one budget" in page and page.count("<b>undecided</b>") == 3 * 5
    assert (
        tmp_path / "page" / "learners" / "curves-0.png"
    ).is_file() and "Two learners, myoHandReorient100-v0" in page
