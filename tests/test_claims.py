"""The claims table (sar.report.claims): the verdict rule, and the claims measured on committed results."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from conftest import copy_legs_item1
from sar.errors import SarError
from sar.evaluate import EpisodeRecord, EvalResult
from sar.report.claims import (
    CLAIMS,
    EARLIER,
    Comparison,
    as_markdown,
    claims_table,
    document,
    evaluate_claim,
    into_document,
    split_superseded,
    untested,
    verdict,
)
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


def _config(env: str, seed: int, method: str) -> TrainConfig:
    extra = {"sar": {"synergies": "s.npz"}, "curr": {"init_from": "play"}}.get(method, {})
    return TrainConfig(env, 100, Method(method), seed=seed, **extra)


def _run(tmp: Path, seed: int, method: str, success: list[bool]) -> RunRecord:
    episodes = tuple(EpisodeRecord(1.0, 50, s, s, 0.0, False) for s in success)
    config = _config(R100, seed, method)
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


def test_a_superseded_folders_rows_move_to_the_earlier_table_once_its_successor_has_them(tmp_path):
    def experiment(name: str, seeds: int, methods: tuple[str, ...], superseded_by: str | None) -> Experiment:
        runs = [
            _run(tmp_path / name, s, m, [i < 30 for i in range(100)]) for s in range(seeds) for m in methods
        ]
        return Experiment(tmp_path / name, "reorient", "quick", runs=runs, superseded_by=superseded_by)

    def names(rows: list) -> set[str]:
        return {Path(r.folder).name for r in rows}

    early = experiment("early", 1, ("sar", "e2e"), "campaign")
    campaign = experiment("campaign", 3, ("sar",), None)
    rows = claims_table([early, campaign])
    assert names(rows) == {"early"}
    assert split_superseded(rows, [early, campaign]) == (
        rows,
        [],
    )  # the campaign has no row yet: early stands
    campaign.runs += experiment("campaign", 3, ("e2e",), None).runs
    rows = claims_table([early, campaign])
    current, earlier = split_superseded(rows, [early, campaign])
    assert names(current) == {"campaign"} and names(earlier) == {"early"}
    assert {r.claim.key for r in current} == {r.claim.key for r in earlier}
    text = as_markdown(current, earlier)
    assert text.index("Verdict rule") < text.index(EARLIER) < text.index("Not tested yet")
    # a chain, earliest -> early -> campaign, moves both; a folder naming itself, or a cycle, is refused
    chain = [experiment("earliest", 1, ("sar", "e2e"), "early"), early, campaign]
    current, earlier = split_superseded(claims_table(chain), chain)
    assert names(current) == {"campaign"} and names(earlier) == {"earliest", "early"}
    campaign.superseded_by = "campaign"
    with pytest.raises(SarError, match="names the folder itself"):
        split_superseded(claims_table(chain), chain)
    campaign.superseded_by = "earliest"
    with pytest.raises(SarError, match="forms a cycle"):
        split_superseded(claims_table(chain), chain)


def _ablation_run(tmp: Path, seed: int, variant: str, success: list[bool]) -> RunRecord:
    """A changed SAR-RL run where the ablation recipes write it: seedN/ablations/<kind>/<value>/."""
    run = _run(tmp, seed, "sar", success)
    return RunRecord(
        tmp / f"seed{seed}" / "ablations" / variant, run.config, "ablation", 0, [], run.evals, True
    )


def test_an_ablation_claim_compares_the_shipped_sar_rl_with_its_changed_runs_in_a_table_of_its_own(tmp_path):
    decoding = next(c for c in CLAIMS if c.key == "ablation-decoding-final")
    runs = []
    for seed, (shipped, direct, random, e2e) in enumerate(
        [(30, 10, 40, 20), (28, 12, 45, 21), (33, 9, 38, 22)]
    ):
        runs.append(_run(tmp_path, seed, "sar", [i < shipped for i in range(100)]))
        runs.append(_run(tmp_path, seed, "e2e", [i < e2e for i in range(100)]))
        runs.append(_ablation_run(tmp_path, seed, "decoding/direct", [i < direct for i in range(100)]))
        runs.append(_ablation_run(tmp_path, seed, "random/random", [i < random for i in range(100)]))
    experiment = Experiment(tmp_path / "quick", "reorient", "quick", runs=runs)
    row = evaluate_claim(decoding, experiment)
    assert row is not None and row.seeds == [0, 1, 2] and row.sar.value == pytest.approx(0.303, abs=1e-3)
    (direct,) = row.comparisons  # the changed run alone: RL-E2E, in the folder, plays no part here
    assert direct.baseline == "sar@decoding/direct" and direct.per_seed == {0: 0.10, 1: 0.12, 2: 0.09}
    assert direct.direction.lo == 1.0 and row.verdict == "reproduced"
    assert "SAR-RL with the reference's decoding 0.103 [" in row.cells()["baselines"]
    assert "per seed 0.100, 0.120, 0.090 (P(SAR-RL better) 1.00" in row.cells()["baselines"]
    random = evaluate_claim(next(c for c in CLAIMS if c.key == "ablation-random-final"), experiment)
    assert random is not None and random.verdict == "contradicted"  # the random representation learned better
    # the changed runs are never taken for SAR-RL's own: the headline row has the shipped runs alone
    headline = evaluate_claim(HEADLINE, experiment)
    assert headline is not None and headline.sar_per_seed == {0: 0.30, 1: 0.28, 2: 0.33}
    assert [c.baseline for c in headline.comparisons] == ["e2e"]
    assert evaluate_claim(next(c for c in CLAIMS if c.key == "ablation-phi0-final"), experiment) is None
    text = as_markdown(claims_table([experiment]))
    ablations = text[text.index("The ablations (campaign item 4") :]
    assert "| SAR-RL as shipped [95% CI] | SAR-RL changed in one thing [95% CI] |" in ablations
    assert ablations.count("| reproduced |") == 2 and ablations.count("| contradicted |") == 2  # final, any
    assert "SAR-RL at phi 0.66 beats SAR-RL at phi 0 (no SAR)" in ablations.split("Not tested yet")[1]
    assert "SAR-RL with the reference's" not in text[: text.index("The ablations (campaign item 4")]
    # a changed run still training, and a seed the changed runs lack: left out of the row, and named
    runs[2] = dataclasses.replace(runs[2], done=False)  # seed 0's decoding run
    row = evaluate_claim(decoding, Experiment(tmp_path / "quick", "reorient", "quick", runs=runs[:-2]))
    assert row is not None and row.seeds == [1]
    assert "SAR-RL with the reference's decoding has no finished, evaluated seeds 0, 2" in row.verdict


def test_the_ablation_claims_name_runs_the_ablation_recipes_write(tmp_path):
    """Each ``sar@<variant>`` is the variant of a folder that `sar run reorient-<kind>` trains."""
    from sar.experiments.ablations import ABLATIONS, plan_ablation
    from sar.experiments.phases import TrainPhase
    from sar.report.claims import VARIANTS
    from sar.report.summary import variant_of

    planned = {
        variant_of(Path(p.run_dir))
        for name in ("reorient-decoding", "reorient-random", "reorient-phi")
        for p in plan_ablation(ABLATIONS[name], "quick", [0], tmp_path / "ablations" / "out")
        if isinstance(p, TrainPhase)
    }  # a results folder under a folder named "ablations": still read below the seed folder
    named = {b.partition("@")[2] for c in CLAIMS if c.group == "ablation" for b in c.baselines}
    assert named == set(VARIANTS) and named <= planned and "" in planned  # and the shipped SAR-RL run
    assert variant_of(tmp_path / "ablations" / "reorient" / "quick" / "seed0" / "sar") == ""


def test_the_committed_results_in_the_claims_table(legacy_results):
    experiments = find_experiments(legacy_results)
    rows = claims_table(experiments)
    humanoid = next(r for r in rows if r.claim.key == "humanoid")
    # RL-E2E 6,558 vs SAR-RL 3,929 at 600k samples (docs/results.md): one seed, and the baseline better
    assert humanoid.sar.value == pytest.approx(3929.4, abs=0.1)
    assert humanoid.comparisons[0].estimate.value == pytest.approx(6558.1, abs=0.1)
    assert humanoid.verdict == "contradicted (one seed)"
    assert {r.claim.key for r in rows} >= {"reorient100-final", "zero-shot-id", "zero-shot-real", "humanoid"}
    headline = {c.key for c in untested(rows) if c.group == "headline"}
    assert headline == {"legs-flat", "legs-rough", "legs-transfer"}
    text = as_markdown(rows)
    assert "Verdict rule" in text and "Not tested yet" in text and "MyoLegs on flat ground" in text


def test_the_table_goes_between_its_two_lines_and_nowhere_else():
    doc = "# Results\n\n<!-- sar claims: begin -->\nold table\n<!-- sar claims: end -->\n\nmore\n"
    assert into_document(doc, "| new |\n", "r.md") == doc.replace("old table", "| new |")
    assert into_document(into_document(doc, "| new |", "r.md"), "| new |", "r.md") == doc.replace(
        "old table", "| new |"
    )  # idempotent
    swapped = "<!-- sar claims: end -->\n<!-- sar claims: begin -->\n"
    for bad in ("# Results\n", doc + "<!-- sar claims: begin -->\n", doc.replace("begin", "end"), swapped):
        with pytest.raises(SarError, match=r"r\.md needs one claims block"):
            into_document(bad, "| new |", "r.md")


def test_docs_results_md_holds_the_table_of_the_committed_results():
    """The claims table in docs/results.md is what `sar claims docs/results` gives: an export that changes a
    row without the document following (`sar claims docs/results --into docs/results.md`) fails here."""
    root = Path(__file__).parents[1]
    if not (root / "docs/results").is_dir():
        pytest.skip("no docs/results here (an installed package without the repository's docs)")
    experiments = find_experiments(root / "docs/results")
    table = document(experiments)
    text = (root / "docs/results.md").read_text(encoding="utf-8")
    assert into_document(text, table, "docs/results.md") == text, (
        "docs/results.md's claims table is stale: run `sar claims docs/results --into docs/results.md`"
    )


def test_sar_claims_into_a_document_and_its_check(tmp_path):
    import subprocess
    import sys

    results = tmp_path / "results"
    results.mkdir()  # no experiments: the table says every claim is untested
    doc = tmp_path / "notes.md"
    doc.write_text("# Notes\n\n<!-- sar claims: begin -->\n<!-- sar claims: end -->\n\nmine\n")

    def claims(*args: str) -> subprocess.CompletedProcess:
        command = [sys.executable, "-m", "sar.cli", "claims", str(results), *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=600)

    stale = claims("--into", str(doc), "--check")
    assert stale.returncode == 1 and "is not what" in stale.stderr and "--into" in stale.stderr
    written = claims("--into", str(doc))
    assert written.returncode == 0 and "claims table updated" in written.stdout
    text = doc.read_text()
    assert "Not tested yet" in text and text.startswith("# Notes\n\n<!-- sar claims: begin -->\n")
    assert text.endswith("<!-- sar claims: end -->\n\nmine\n")
    assert claims("--into", str(doc), "--check").returncode == 0
    lone = claims("--check")
    assert lone.returncode == 2
    assert lone.stderr.strip() == (
        "sar: error: --check goes with --into FILE: the document whose table to check"
    )
    bare = tmp_path / "bare.md"
    bare.write_text("# no block\n")
    refused = claims("--into", str(bare))
    assert refused.returncode == 2 and "needs one claims block" in refused.stderr


def test_an_evaluation_of_one_repeated_episode_is_said_to_have_no_interval(tmp_path):
    # the campaign's legs runs: on myoLegWalk-v0 every reset is alike, so 50 deterministic episodes are one
    copy_legs_item1(tmp_path / "locomotion-quick")
    rows = {r.claim.key: r for r in claims_table(find_experiments(tmp_path))}
    flat = [r for r in rows.values() if "flat" in r.claim.text]
    rough = [r for r in rows.values() if "rough" in r.claim.text and "zero-shot" in r.claim.text]
    assert flat and flat[0].verdict.endswith("so its interval is a point")
    assert rough and "interval is a point" not in rough[0].verdict  # 50 distinct rough-terrain episodes


def test_results_are_read_beside_a_live_run_that_rotates_its_checkpoints(tmp_path):
    import shutil

    copy_legs_item1(tmp_path / "locomotion-quick")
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
            assert dirs[:2] == ["curr", "e2e"]
            shutil.rmtree(here / "curr")  # listed, then gone before the walk enters it
    assert e2e in seen and tmp_path / "locomotion-quick/seed0/curr" not in seen
    assert not any("checkpoint" in p.name for p in seen)  # e2e's three were not entered


# ------------------------------------------------------- the rule made precise (2026-12-17, before 3 seeds)
WALK = "myoLegWalk-v0"
FLAT = next(c for c in CLAIMS if c.key == "legs-flat")


def _walk_run(tmp: Path, seed: int, method: str, metres: list[float], unstable: bool = False) -> RunRecord:
    episodes = tuple(EpisodeRecord(1.0, 100, False, False, m, unstable) for m in metres)
    config = _config(WALK, seed, method)
    result = EvalResult(WALK, "distance", 0, True, episodes)
    return RunRecord(tmp / f"seed{seed}" / method, config, "target", 0, [], {WALK: result}, True)


def _row(tmp: Path, claim, runs, recipe="reorient"):
    return evaluate_claim(claim, Experiment(tmp / "quick", recipe, "quick", runs=runs))


def test_a_seed_some_method_lacks_is_left_out_of_the_whole_row_and_named(tmp_path):
    runs = [_run(tmp_path, s, m, [i < 30 for i in range(100)]) for s in range(3) for m in ("sar", "curr")]
    runs.append(_run(tmp_path, 0, "e2e", [i < 10 for i in range(100)]))  # RL-E2E: seed 0 only, so far
    row = _row(tmp_path, HEADLINE, runs)
    assert row.seeds == [0] and row.sar.n == 1 and all(len(c.per_seed) == 1 for c in row.comparisons)
    assert "(one seed)" in row.verdict and "RL-E2E has no finished, evaluated seeds 1, 2" in row.verdict


def test_a_baseline_still_training_holds_the_row_back(tmp_path):
    from dataclasses import replace

    runs = [_run(tmp_path, s, m, [i < 30 for i in range(100)]) for s in range(3) for m in ("sar", "e2e")]
    training = [replace(_run(tmp_path, s, "curr", [i < 5 for i in range(100)]), done=False) for s in range(3)]
    assert _row(tmp_path, HEADLINE, runs + training) is None  # not judged on RL-E2E alone
    row = _row(tmp_path, HEADLINE, runs + training[:1] + [replace(t, done=True) for t in training[1:]])
    assert row.seeds == [1, 2] and "RL+Curr has no finished, evaluated seed 0" in row.verdict


def test_the_exact_mann_whitney_p_counts_ties_as_halves():
    from sar.report.claims import _mann_whitney

    assert _mann_whitney(np.array([0.9, 0.8, 0.85]), np.array([0.1, 0.2, 0.15])) == pytest.approx(1 / 20)
    assert _mann_whitney(np.zeros(3), np.zeros(3)) == 1.0  # all tied: no evidence at all
    # U = 8 of 9 (a tie with the baseline's 0.5 counts 1/2), reached by the 3 splits that put 0.9 and two of
    # the three 0.5s on SAR-RL's side: p = 3 / C(6, 3)
    assert _mann_whitney(np.array([0.5, 0.5, 0.9]), np.array([0.5, 0.1, 0.1])) == pytest.approx(3 / 20)


def test_two_seeds_give_no_verdict_and_three_carry_the_exact_mann_whitney_p(tmp_path):
    sar = {0: 80, 1: 85, 2: 90}
    e2e = {0: 10, 1: 12, 2: 82}  # 8 of 9 pairs won by SAR-RL
    runs = [_run(tmp_path, s, "sar", [i < sar[s] for i in range(100)]) for s in range(3)]
    runs += [_run(tmp_path, s, "e2e", [i < e2e[s] for i in range(100)]) for s in range(3)]
    row = _row(tmp_path, HEADLINE, runs)
    (c,) = row.comparisons
    assert c.direction.value == pytest.approx(8 / 9) and c.p_value == pytest.approx(2 / 20)  # of C(6, 3)
    assert c.sign == 1 and "Mann-Whitney p 0.10" in row.cells()["baselines"]  # "better" on p = 0.1
    two = [r for r in runs if r.seed < 2]
    assert _row(tmp_path, HEADLINE, two).verdict.startswith("no verdict yet: 2 seeds")


def test_one_seed_walking_far_does_not_reproduce_a_distance(tmp_path):
    sar = {0: 11.8, 1: -1.0, 2: -0.9}  # the best seed reaches 11.7 m, the mean is 3.3 m
    runs = [_walk_run(tmp_path, s, "sar", [sar[s]] * 5) for s in range(3)]
    runs += [_walk_run(tmp_path, s, "e2e", [-1.2 - 0.01 * s] * 5) for s in range(3)]
    row = _row(tmp_path, FLAT, runs, "locomotion")
    assert row.sar.hi >= 11.7 and row.comparisons[0].sign == 1  # reaches it, and every pair is won
    assert row.verdict.startswith("direction reproduced, size not")
    walks = [_walk_run(tmp_path, s, "sar", [10.0 + s] * 5) for s in range(3)] + runs[3:]
    assert _row(tmp_path, FLAT, walks, "locomotion").verdict.startswith("reproduced")


def test_a_baseline_at_zero_meets_any_ratio(tmp_path):
    zero_shot = next(c for c in CLAIMS if c.key == "zero-shot-id")
    env = zero_shot.cells[0][1]

    def run(seed, method, solved):
        episodes = tuple(EpisodeRecord(1.0, 50, s, s, 0.0, False) for s in solved)
        return RunRecord(tmp_path / f"seed{seed}" / method, _config(R100, seed, method), "target", 0, [],
                         {env: EvalResult(env, "success", 0, True, episodes)}, True)  # fmt: skip

    runs = [run(s, "sar", [i < 30 + s for i in range(100)]) for s in range(3)]
    runs += [run(s, m, [False] * 100) for s in range(3) for m in ("e2e", "curr")]
    assert _row(tmp_path, zero_shot, runs).verdict.startswith("reproduced")


def test_an_unstable_episode_never_scores_above_walking_backwards():
    back, broke = (
        EpisodeRecord(1.0, 100, False, False, -1.5, False),
        EpisodeRecord(1.0, 9, True, True, -1.5, True),
    )
    ahead = EpisodeRecord(1.0, 9, True, True, 2.0, True)
    result = EvalResult(WALK, "distance", 0, True, (back, broke, ahead))
    assert result.values("distance").tolist() == [-1.5, -1.5, 0.0]  # no credit for the 2 m before breaking
    assert result.values("solved_final").tolist() == [0.0, 0.0, 0.0]


def test_only_finished_runs_scored_at_their_end_count_and_duplicates_are_refused(tmp_path):
    from dataclasses import replace

    from sar.errors import SarError

    runs = [_run(tmp_path, 0, m, [i < 30 for i in range(100)]) for m in ("sar", "e2e")]
    assert _row(tmp_path, HEADLINE, runs) is not None
    unfinished = [replace(runs[0], done=False), runs[1]]
    assert _row(tmp_path, HEADLINE, unfinished) is None
    # an exported run (done.json, no weights): its evaluation must have scored the step it finished at
    runs[0].path.mkdir(parents=True)
    (runs[0].path / "done.json").write_text('{"num_timesteps": 600}')
    result = runs[0].evals[R100]
    stale = replace(runs[0], evals={R100: replace(result, scored={"step": 300, "basis_sha256": None})})
    assert _row(tmp_path, HEADLINE, [stale, runs[1]]) is None  # scored an earlier policy of the folder
    current = replace(runs[0], evals={R100: replace(result, scored={"step": 600, "basis_sha256": None})})
    assert _row(tmp_path, HEADLINE, [current, runs[1]]) is not None
    with pytest.raises(SarError, match="two SAR-RL runs of seed 0 in one experiment folder"):
        _row(tmp_path, HEADLINE, [runs[0], replace(runs[0], path=tmp_path / "elsewhere"), runs[1]])
    walk = [_walk_run(tmp_path, 0, "sar", [float("nan"), 1.0, 1.0]), _walk_run(tmp_path, 0, "e2e", [0.5] * 3)]
    with pytest.raises(SarError, match="a non-finite distance; evaluate the run again"):
        _row(tmp_path, FLAT, walk, "locomotion")


def test_a_run_copied_into_another_seeds_folder_is_refused(tmp_path):
    import shutil

    from sar.errors import SarError

    copy_legs_item1(tmp_path / "loc")
    shutil.copytree(tmp_path / "loc/seed0/e2e", tmp_path / "loc/seed1/e2e")
    with pytest.raises(SarError, match=r"config\.yaml says seed 0 but the run is under seed1/"):
        find_experiments(tmp_path)


def test_a_row_names_the_precision_of_its_runs_and_each_methods_where_they_differ(tmp_path):
    from dataclasses import replace

    from sar.agents import Precision

    def trained_in(run: RunRecord, precision: str) -> RunRecord:
        return replace(run, config=replace(run.config, agent=replace(run.config.agent, precision=precision)))

    runs = [_run(tmp_path, s, m, [i < 30 for i in range(100)]) for s in range(3) for m in ("sar", "e2e")]
    row = _row(tmp_path, HEADLINE, runs)
    assert row.cells()["precision"] == "precision fp32"  # the default AgentConfig's
    # SAR-RL's seed 2 in bf16, RL-E2E all in bf16; a run from before the record says 'auto'
    mixed = [trained_in(r, Precision.BF16) if r.method == "e2e" or r.seed == 2 else r for r in runs]
    assert _row(tmp_path, HEADLINE, mixed).precisions == "precision SAR-RL bf16+fp32, RL-E2E bf16"
    unknown = [trained_in(r, Precision.AUTO) for r in runs]
    assert _row(tmp_path, HEADLINE, unknown).precisions == "precision not recorded"
    assert "(seeds 0, 1, 2); precision not recorded |" in as_markdown([_row(tmp_path, HEADLINE, unknown)])
