"""Two learners on one recipe at equal samples: does a modern learner change each method's result?

Campaign item 7 (issue 19) puts ``reorient`` at ``fast`` (CrossQ at a quarter of its widths) beside
``reorient`` at ``quick`` (the paper's SAC): the same samples, seeds and evaluation episodes. The plan was
written in docs/results.md before the numbers. Whether SAR helps the modern learner is the claims table's
rows of the ``fast`` folder (:mod:`sar.report.claims`). This module compares each method across the two
learners, on every measure of the recipe's headline claims:

- each side's mean over seeds with its 95% bootstrap interval, and every per-seed value;
- P(a run of the second learner beats a run of the first), with its 95% rliable interval, and the exact
  one-sided Mann-Whitney p beside it;
- the verdict: *better with* the second learner (the interval lies above 0.5), *undecided* (it contains
  0.5) or *worse with* it (it lies below 0.5). With 2 seeds there is none. With one seed the paired bootstrap
  over the same episodes decides, marked "one seed".

As in the claims, only finished runs evaluated on the policy they finished with count, on the seeds both
sides have; a seed one side lacks is named. Whether SAR's effect differs between the learners (an
interaction) is not tested: with 3 seeds per cell such a test has no power.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from sar.experiments import RECIPES
from sar.experiments.recipe import Budget
from sar.report.claims import (
    CLAIMS,
    Claim,
    Comparison,
    _estimate,
    _format,
    _mean_over_cells,
    _per_seed_text,
    _run_for,
    _runs,
    compare,
    display,
    run_precisions,
    seed_list_text,
)
from sar.report.collect import Experiment, learner_of
from sar.report.figures import (
    COLOURS,
    LABELS,
    ORDER,
    Figure,
    _curve,
    _on_grid,
    metric_label,
    pyplot,
    save_figure,
    seeds_text,
)
from sar.report.stats import Estimate, curve_band
from sar.tasks import task_for_env

ALGOS = {"sac": "SAC", "tqc": "TQC", "crossq": "CrossQ", "simba": "SimBa"}
METRICS = {
    "success_final": "success at the final step",
    "success_any": "success at any step",
    "distance_m": "metres walked",
    "return": "return",
}


def _budget(experiment: Experiment) -> Budget | None:
    recipe = RECIPES.get(experiment.recipe or "")
    return recipe.presets.get(experiment.preset or "") if recipe else None


def learner_name(experiment: Experiment) -> str:
    """The learner of the folder's preset, and the preset: ``CrossQ (fast)``."""
    budget = _budget(experiment)
    algo = str(budget.agent.algo) if budget else "?"
    return f"{ALGOS.get(algo, algo)} ({experiment.preset})"


def _comparable(first: Budget, second: Budget) -> bool:
    """Equal budgets (samples, evaluations, run settings) with different learners: another algorithm or
    other widths (two presets that differ only in envs or updates per sample are not two learners)."""
    same = dataclasses.replace(second, agent=first.agent, why=first.why) == first
    return same and learner_of(first.agent)[:3] != learner_of(second.agent)[:3]  # algo or widths, not envs


def learner_pairs(experiments: Sequence[Experiment]) -> list[tuple[Experiment, Experiment]]:
    """Every two folders of one recipe whose presets have equal budgets and different learners, the paper's
    SAC first; a folder superseded by another (experiment.json's ``superseded_by``) is left out."""
    standing = [e for e in experiments if not e.superseded_by and _budget(e) is not None]
    pairs = []
    for a, b in itertools.combinations(standing, 2):
        first, second = _budget(a), _budget(b)
        if a.recipe != b.recipe or first is None or second is None or not _comparable(first, second):
            continue
        if str(second.agent.algo) == "sac" and str(first.agent.algo) != "sac":
            a, b = b, a
        pairs.append((a, b))
    return pairs


def measure_name(claim: Claim) -> str:
    """What a claim measures, without its sizes: ``myoHandReorient100-v0, success at the final step``."""
    envs = [env for _, env in claim.cells]
    where = envs[0] if len(envs) == 1 else "mean over " + ", ".join(envs)
    return f"{where}, {METRICS[claim.metric]}"


def measures(recipe: str) -> list[Claim]:
    """The recipe's headline claims, one per measure (their cells and metric; their sizes are not used)."""
    seen: dict[tuple, Claim] = {}
    for claim in CLAIMS:
        if claim.recipe == recipe and claim.group == "headline":
            seen.setdefault((claim.cells, claim.metric), claim)
    return list(seen.values())


@dataclass(frozen=True)
class LearnerRow:
    """One method on one measure, the two learners' folders compared."""

    measure: str
    method: str
    folders: str
    """Both folders, with the samples."""
    precisions: str
    """Each side's precisions (:func:`sar.report.claims.run_precisions`), ``fp32 vs bf16``: where they
    differ, the row compares learner and precision together (docs/results.md, campaign item 7)."""
    learners: tuple[str, str]
    seeds: list[int]
    comparison: Comparison
    """The second learner's runs against the first's: its ``estimate`` and ``per_seed`` are the first's."""
    second: Estimate
    second_per_seed: dict[int, float]
    verdict: str

    @property
    def first(self) -> Estimate:
        return self.comparison.estimate

    def cells(self) -> dict[str, str]:
        """The row as text, for the page and for docs/results.md."""
        digits = 2 if "metres" in self.measure else 0 if self.measure.endswith("return") else 3
        c = self.comparison
        named = "P(B beats A)" if c.direction.n >= 2 else "B - A"
        p = "" if c.p_value is None else f", Mann-Whitney p (B above A) {c.p_value:.2f}"
        direction = (
            f"{named} {_format(c.direction, 2 if c.direction.n >= 2 else digits)}{p}"
            if math.isfinite(c.direction.value)
            else "none: not the same episodes"
        )
        return {
            "measure": self.measure,
            "method": display(self.method),
            "folders": self.folders,
            "seeds": ("seed " if len(self.seeds) == 1 else "seeds ") + ", ".join(map(str, self.seeds)),
            "precision": "precision " + self.precisions,
            "first": f"{self.learners[0]} {_format(self.first, digits)}; per seed "
            + _per_seed_text(c.per_seed, digits),
            "second": f"{self.learners[1]} {_format(self.second, digits)}; per seed "
            + _per_seed_text(self.second_per_seed, digits),
            "direction": direction,
            "verdict": self.verdict,
        }


def _episode_sets(experiment: Experiment, claim: Claim, method: str, seed: int) -> list[tuple[int, int]]:
    """The evaluation episodes of ``method``'s seed-``seed`` run on each cell: (episode-set seed, count)."""
    sets = []
    for role, env in claim.cells:
        run = _run_for(experiment.runs, seed, method, role, env)
        result = run.evals.get(env) if run is not None else None
        sets.append((result.seed, len(result.episodes)) if result is not None else (-1, 0))
    return sets


def _samples(experiment: Experiment, method: str, seeds: list[int], claim: Claim) -> set[int]:
    """The samples of the runs the measure's numbers come from (not, e.g., a few-shot run evaluated on the
    same env): rows of the envs those runs were trained on, as the claims table counts them."""
    trained = {
        run.config.env_id
        for s in seeds
        for role, env in claim.cells
        if (run := _run_for(experiment.runs, s, method, role, env)) is not None
    }
    return {
        r["samples_total"]
        for r in experiment.rows
        if r["method"] == method and not r["variant"] and r["seed"] in seeds and r["trained_on"] in trained
    }


def _folders(pair: tuple[Experiment, Experiment], method: str, seeds: list[int], claim: Claim) -> str:
    samples = [sorted(_samples(e, method, seeds, claim)) for e in pair]
    text = " vs ".join(e.root.name for e in pair)
    if samples[0] and samples[0] == samples[1]:
        return text + ": " + " / ".join(f"{s:,}" for s in samples[0]) + " samples"
    return (
        text + ": " + " vs ".join(" / ".join(f"{s:,}" for s in side) or "?" for side in samples) + " samples"
    )


def compare_method(pair: tuple[Experiment, Experiment], claim: Claim, method: str) -> LearnerRow | None:
    """``method`` on ``claim``'s measure in both folders (None until both have a finished, evaluated
    common seed)."""
    found = [_runs(e, claim, method) for e in pair]
    seeds = sorted(set(found[0]) & set(found[1]))
    if not seeds:
        return None
    first = {s: found[0][s] for s in seeds}
    second = {s: found[1][s] for s in seeds}
    learners = (learner_name(pair[0]), learner_name(pair[1]))
    unpaired = len(seeds) == 1 and _episode_sets(pair[0], claim, method, seeds[0]) != _episode_sets(
        pair[1], claim, method, seeds[0]
    )
    if unpaired:  # one seed, and the two sides were not evaluated on the same episodes: nothing to pair
        nothing = Estimate(math.nan, math.nan, math.nan, 1)
        (seed,) = seeds
        comparison = Comparison(method, _estimate(first), nothing, {seed: _mean_over_cells(first[seed])})
        verdict = "no verdict: one seed, evaluated on different episodes, so no paired difference"
    else:
        comparison = compare(method, second, first)  # P(a B run beats an A run); one seed: B - A
        verdict = {1: f"better with {learners[1]}", -1: f"worse with {learners[1]}", 0: "undecided"}[
            comparison.sign
        ] + ("; one seed" if len(seeds) == 1 else "")
    if len(seeds) == 2:
        verdict = "no verdict yet: 2 seeds (the plan needs 3, or 1 marked as one)"
    left_out = {
        learners[i]: sorted(set(found[i]) - set(seeds)) for i in range(2) if set(found[i]) - set(seeds)
    }
    if left_out:
        verdict += "; left out, as the other side lacks them: " + ", ".join(
            f"{name}'s {seed_list_text(gone)}" for name, gone in left_out.items()
        )
    return LearnerRow(
        measure_name(claim),
        method,
        _folders(pair, method, seeds, claim),
        " vs ".join("+".join(sorted(run_precisions(e, claim, method, seeds))) or "?" for e in pair),
        learners,
        seeds,
        comparison,
        _estimate(second),
        {s: _mean_over_cells(cells) for s, cells in second.items()},
        verdict,
    )


def learner_rows(experiments: Sequence[Experiment]) -> tuple[list[LearnerRow], list[str]]:
    """Every method on every measure of every pair of :func:`learner_pairs`, and, as text per pair and
    method, the measures not compared yet (no finished, evaluated common seed)."""
    rows, waiting = [], []
    for pair in learner_pairs(experiments):
        recipe_measures = measures(pair[0].recipe or "")
        missing: dict[str, list[str]] = {}  # in the claims' order: SAR-RL, then the baselines
        for claim in recipe_measures:
            for method in ("sar", *claim.baselines):
                row = compare_method(pair, claim, method)
                if row is not None:
                    rows.append(row)
                missing.setdefault(method, []).extend([] if row else [measure_name(claim)])
        for method, names in missing.items():
            if names:
                which = "every measure" if len(names) == len(recipe_measures) else "; ".join(names)
                waiting.append(f"{' vs '.join(e.root.name for e in pair)}: {display(method)} on {which}")
    return rows, waiting


def learner_curves(pair: tuple[Experiment, Experiment], path: Path) -> Figure | None:
    """Each method's learning curves on the recipe's train env under both learners (the first solid, the
    second dashed), mean and 95% band over the finished runs' seeds; None when neither has one."""
    env = RECIPES[pair[0].recipe or ""].train_env
    metric = task_for_env(env).metric
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    sources: set[str] = set()
    for method in ORDER:
        for experiment, style in zip(pair, ("-", "--"), strict=True):
            runs = [r for r in experiment.runs_of("target") if r.method == method and r.done]
            curves = [c for r in runs if (c := _curve(r, metric)) is not None]
            if not curves:
                continue
            sources |= {source for _, _, source in curves}
            points = [(x, y) for x, y, _ in curves]
            same_steps = all(source == "eval" for _, _, source in curves)
            x, mean, lo, hi = curve_band(points if same_steps else _on_grid(points))
            label = f"{LABELS[method]}, {learner_name(experiment)} ({seeds_text(len(curves))})"
            ax.plot(x / 1e3, mean, color=COLOURS[method], ls=style, label=label)
            if len(curves) > 1:
                ax.fill_between(x / 1e3, lo, hi, color=COLOURS[method], alpha=0.12, lw=0)
    if not sources:
        plt.close(fig)
        return None
    on_evals = sources == {"eval"}
    ax.set_xlabel("samples counted from the start of play (thousands)")
    ax.set_ylabel(metric_label(metric, "eval" if on_evals else "train")[1])
    if metric.is_success:
        ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    names = " vs ".join(e.root.name for e in pair)
    ax.set_title(f"{env}: {' (solid) vs '.join(learner_name(e) for e in pair)} (dashed)", fontsize=10)
    shown = "evaluations during training" if on_evals else "training episodes"
    caption = (
        f"Learning curves on {env} of {names} ({shown}), finished runs only: mean over seeds, band: 95% "
        "bootstrap interval (2+ seeds). SAR-RL and RL+Curr start after their play run's samples. Equal "
        "samples, not equal compute."
    )
    return Figure(f"learners-{names}", f"Two learners, {env}", save_figure(fig, path), caption)


INTRO = (
    "The learners (campaign item 7, planned in docs/results.md before its numbers): each method trained "
    "with learner A (the paper's SAC where a side has it) and learner B at equal budgets (two presets of "
    "one recipe that differ only in the agent), compared on the same seeds and evaluation episodes. P(B "
    "beats A): the probability that a run with B beats a run with A (rliable, 95% interval), with the "
    "exact one-sided Mann-Whitney p of B's per-seed means above A's. Verdict: better with B / undecided /"
    " worse with B as that interval lies above 0.5, contains it, or lies below it; no verdict with 2 "
    "seeds; with one seed, the paired difference B - A over the same episodes, against 0. Equal samples, "
    "not equal compute. The folders column names each side's precision (bf16, fp32): where they differ, "
    "a row compares learner and precision together. Whether SAR helps learner B is B's folder's rows in "
    "the claims table."
)


def as_markdown(rows: Sequence[LearnerRow], waiting: Sequence[str]) -> str:
    """The learners' table with its note, then what is not compared yet; '' when no two folders pair."""
    if not rows and not waiting:
        return ""
    text = INTRO + "\n"
    if rows:
        lines = [
            "| measure | method | folders (seeds) | learner A [95% CI] | learner B [95% CI] | B against A "
            "[95% CI] | verdict |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in rows:
            c = row.cells()
            lines.append(
                f"| {c['measure']} | {c['method']} | {c['folders']} ({c['seeds']}); {c['precision']} "
                f"| {c['first']} | {c['second']} | {c['direction']} | {c['verdict']} |"
            )
        text += "\n" + "\n".join(lines) + "\n"
    if waiting:
        text += (
            "\nNot compared yet (no finished, evaluated runs of the method on a common seed in both "
            "folders):\n\n" + "".join(f"- {w}\n" for w in waiting)
        )
    return text
