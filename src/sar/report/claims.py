"""The paper's headline claims against what a results folder measured, each with its interval and a verdict.

The verdict follows the rule written at the top of docs/results.md, decided before the campaign's numbers:

- *reproduced*: our intervals satisfy the claim as the paper states it (:class:`Claim`'s ``kind``: SAR-RL's
  lower bound above a threshold and each baseline's upper bound below one; or SAR-RL's mean above 0 and at
  least a ratio times each baseline's (a baseline at 0 meets any ratio); or SAR-RL's interval reaching the
  paper's SAR-RL value while lying wholly above the paper's baseline value, and each baseline's reaching
  down to the paper's baseline value) and the direction holds;
- *direction reproduced, size not*: the direction holds (below) but the stated size does not;
- *not reproduced at this budget*: the direction's interval is undecided;
- *contradicted*: the direction's interval says the baseline is better.

The direction: with 2 or more seeds, rliable's probability that a SAR-RL run beats a baseline run (its 95%
stratified bootstrap interval above 0.5, containing 0.5, or below 0.5); with one seed, the difference of
the two policies' means over the evaluation episodes, which are the same episodes for every method of a
seed, with a paired bootstrap interval over episodes (above 0, containing 0, below 0). Means over seeds
(the interquartile mean of 3 values is not worth its name) come with a percentile bootstrap interval over
seeds; one seed's mean with a bootstrap interval over its episodes. Unstable-simulation episodes count as
failures, with no credit for distance (:mod:`sar.evaluate`).

Seeds: every method of a row is compared on the same seeds, those SAR-RL and each baseline present all have;
a seed some method lacks is left out of the whole row and named in its verdict. The plan is for 3 seeds or
1: with 2 there is no verdict yet. Beside P(SAR-RL better) stands the exact one-sided Mann-Whitney p of the
per-seed means: with 3 seeds the bootstrap interval can lie above 0.5 on 8 of 9 pairs won (p = 0.10).
Only finished runs count, with evaluations of the policy they finished with (:func:`_current`); a row waits
until every method the folder has runs of has finished a common seed; two runs of one method and seed in
one folder are refused.

The ablation claims (``group="ablation"``, campaign item 4, planned in docs/results.md before their numbers)
follow the same rule with SAR-RL as shipped against SAR-RL changed in one thing (a baseline named
``sar@<variant>``, the run under ``seedN/ablations/<variant>/``). They state a direction only (``kind``
'direction'), so the direction decides.
"""

from __future__ import annotations

import functools
import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sar.errors import SarError
from sar.report.collect import Experiment, RunRecord, precision_label
from sar.report.stats import CONFIDENCE, REPS, Estimate, bootstrap_mean, probability_of_improvement

NAMES = {"sar": "SAR-RL", "curr": "RL+Curr", "e2e": "RL-E2E"}
VARIANTS = {
    "decoding/direct": "SAR-RL with the reference's decoding",
    "random/random": "SAR-RL with a random representation",
    "phi/phi-0": "SAR-RL at phi 0",
    "phi/phi-1": "SAR-RL at phi 1",
}
"""The ablation runs a claim can compare with (``sar@<variant>``: :func:`sar.report.summary.variant_of`)."""


def _split(method: str) -> tuple[str, str]:
    """``sar@phi/phi-0`` -> ('sar', 'phi/phi-0'); a method's own runs have the variant ''."""
    name, _, variant = method.partition("@")
    return name, variant


def display(method: str) -> str:
    """A method, or an ablation variant of one, as the tables name it."""
    name, variant = _split(method)
    return VARIANTS.get(variant, f"{NAMES.get(name, name)} ({variant})") if variant else NAMES.get(name, name)


@dataclass(frozen=True)
class Claim:
    """One headline claim of the paper, and how to test it on one experiment folder."""

    key: str
    text: str
    """The claim in words."""
    paper: str
    """The paper's numbers."""
    recipe: str
    cells: tuple[tuple[str, str], ...]
    """(role, eval env) pairs whose scores are averaged per run: ('target', env) for the run trained on
    the recipe's train env, ('transfer', env) for the run trained on that transfer env."""
    metric: str
    """success_final, success_any, distance_m or return."""
    kind: str
    """'threshold' (``sar_at_least`` / ``baselines_below``), 'ratio' (``ratio``), 'values'
    (``sar_value`` / ``baseline_value``) or 'direction' (no size: the direction alone decides)."""
    baselines: tuple[str, ...] = ("e2e", "curr")
    """Methods, or ablation variants of SAR-RL (``sar@<variant>``)."""
    sar_at_least: float = 0.0
    baselines_below: float = 0.0
    ratio: float = 1.0
    sar_value: float = 0.0
    baseline_value: float = 0.0
    group: str = "headline"
    """'headline' (the paper's headline claims) or 'ablation' (item 4: a table of its own)."""


REORIENT_ZERO_SHOT = (("ID", "myoHandReorientID-v0"), ("OOD", "myoHandReorientOOD-v0"))
LEG_TRANSFER = (
    "myoLegHillyTerrainWalk-v0",
    "myoLegStairTerrainWalk-v0",
    "myoLegRoughTerrainWalk-v0",
    "sarLegWalkDiagonal-v0",
)
CLAIMS: tuple[Claim, ...] = (
    *(
        Claim(
            f"reorient100-{rule}",
            f"Reorient100: SAR-RL above 70% success, both baselines below 20% (success at {where})",
            "> 70% vs < 20%",
            "reorient",
            (("target", "myoHandReorient100-v0"),),
            f"success_{rule}",
            "threshold",
            sar_at_least=0.70,
            baselines_below=0.20,
        )
        for rule, where in (("final", "the final step"), ("any", "any step"))
    ),
    *(
        Claim(
            f"zero-shot-{name.lower()}",
            f"Zero-shot on {name} objects: SAR-RL more than 3x each baseline (success at the final step)",
            "> 3x",
            "reorient",
            (("target", env),),
            "success_final",
            "ratio",
            ratio=3.0,
        )
        for name, env in REORIENT_ZERO_SHOT
    ),
    Claim(
        "zero-shot-real",
        "Zero-shot on real objects: SAR-RL more than 2x each baseline (our 8 substitute objects; final step)",
        "> 2x",
        "reorient",
        (("target", "sarHandReorientRealObjs-v0"),),
        "success_final",
        "ratio",
        ratio=2.0,
    ),
    Claim(
        "legs-flat",
        "MyoLegs on flat ground: SAR-RL walks 11.7 m, RL-E2E 0.8 m",
        "11.7 m vs 0.8 m",
        "locomotion",
        (("target", "myoLegWalk-v0"),),
        "distance_m",
        "values",
        baselines=("e2e",),
        sar_value=11.7,
        baseline_value=0.8,
    ),
    Claim(
        "legs-rough",
        "MyoLegs zero-shot on rough terrain: SAR-RL 2.3 m, RL-E2E 0.8 m",
        "2.3 m vs 0.8 m",
        "locomotion",
        (("target", "myoLegRoughTerrainWalk-v0"),),
        "distance_m",
        "values",
        baselines=("e2e",),
        sar_value=2.3,
        baseline_value=0.8,
    ),
    Claim(
        "legs-transfer",
        "MyoLegs transfer (hilly, stairs, rough, diagonal; mean over the four): SAR-RL ~8 m, RL-E2E ~0.5 m",
        "~8 m vs ~0.5 m",
        "locomotion",
        tuple(("transfer", env) for env in LEG_TRANSFER),
        "distance_m",
        "values",
        baselines=("e2e",),
        sar_value=8.0,
        baseline_value=0.5,
    ),
    Claim(
        "humanoid",
        "Humanoid: SAR-RL 3x RL-E2E's return at the same total samples (paper: 6104 at 1.25M, Humanoid-v2)",
        "3x (6104)",
        "humanoid",
        (("target", "Humanoid-v5"),),
        "return",
        "ratio",
        baselines=("e2e",),
        ratio=3.0,
    ),
    Claim(
        "shadow-transfer",
        "Shadow Hand, egg play -> capsule and cylinder: SAR-RL ~2x RL-E2E (mean of the two; final step)",
        "~2x",
        "shadowhand-transfer",
        (("target", "sarShadowCapsuleRotateDense-v0"), ("transfer", "sarShadowCylinderRotateDense-v0")),
        "success_final",
        "ratio",
        baselines=("e2e",),
        ratio=2.0,
    ),
    Claim(
        "shadow-reorient",
        "Shadow Hand Reorient100 analog: SAR-RL ~2x RL-E2E (the paper: ~2x faster learning; here final "
        "success at the end of training)",
        "~2x",
        "shadowhand-reorient",
        (("target", "sarShadowReorient100Dense-v0"),),
        "success_final",
        "ratio",
        baselines=("e2e",),
        ratio=2.0,
    ),
    *(
        Claim(
            f"ablation-{key}-{rule}",
            f"{text} on Reorient100 (success at {where})",
            paper,
            "reorient",
            (("target", "myoHandReorient100-v0"),),
            f"success_{rule}",
            "direction",
            baselines=(f"sar@{variant}",),
            group="ablation",
        )
        for key, variant, text, paper in (
            ("decoding", "decoding/direct",
             "This project's own claim: SAR-RL with the space-correct decoding beats it with the reference's",
             "none (ours: docs/synergies.md)"),
            ("random", "random/random", "SAR-RL beats SAR-RL with a random representation of SAR's shapes",
             "SAR better (appendix figure)"),
            ("phi0", "phi/phi-0", "SAR-RL at phi 0.66 beats SAR-RL at phi 0 (no SAR)",
             "0.7 vs < 0.2 (appendix figure)"),
            ("phi1", "phi/phi-1", "SAR-RL at phi 0.66 beats SAR-RL at phi 1 (SAR alone)",
             "0.7 vs ~0.6 (appendix figure)"),
        )
        for rule, where in (("final", "the final step"), ("any", "any step"))
    ),
)  # fmt: skip


# ------------------------------------------------------------------------------------------ the numbers
def _episode_values(run: RunRecord, env: str, metric: str) -> np.ndarray:
    """Per-episode scores, an unstable episode counting as a failure (:meth:`EvalResult.values`); refused
    when there are none or one is not a finite number."""
    key = {"success_final": "solved_final", "success_any": "solved_any", "distance_m": "distance",
           "return": "episode_return"}[metric]  # fmt: skip
    values = run.evals[env].values(key)
    problem = (
        "no episodes" if not values.size else None if np.isfinite(values).all() else f"a non-finite {key}"
    )
    if problem:
        raise SarError(f"{run.path / 'eval' / (env + '.json')}: {problem}; evaluate the run again (sar eval)")
    return values


def _current(run: RunRecord, env: str) -> bool:
    """Whether ``run`` finished and its evaluation on ``env`` scored the policy it finished with
    (:func:`sar.rundir.scored_matches`: the step and the hashes of the weights and basis; for an exported
    run, which has no weights, the step and basis). An evaluation written before the ``scored`` record
    existed (the results committed before the evidence campaign) has nothing to check and counts."""
    if not run.done or env not in run.evals:
        return False
    scored = run.evals[env].scored
    return not scored or _scored_now(run.path, json.dumps(scored, sort_keys=True))


@functools.lru_cache(maxsize=4096)
def _scored_now(run_dir: Path, scored: str) -> bool:
    """Cached: each claim asks again about the same runs, and a live run's check hashes its weights."""
    from sar.rundir import scored_matches

    return scored_matches(json.loads(scored), run_dir)


def _has_runs(experiment: Experiment, claim: Claim, method: str) -> bool:
    """Whether the folder holds any run of ``method`` for the claim's cells, finished or not, of any seed."""
    return any(_is_for(run, method, role, env) for run in experiment.runs for role, env in claim.cells)


def _runs(experiment: Experiment, claim: Claim, method: str) -> dict[int, list[np.ndarray]]:
    """Per seed, the per-episode scores of ``method`` on each of the claim's cells (seeds missing a cell
    are left out)."""
    found: dict[int, list[np.ndarray]] = {}
    for seed in experiment.seeds:
        cells = []
        for role, env in claim.cells:
            run = _run_for(experiment.runs, seed, method, role, env)
            if run is None or not _current(run, env):
                break
            cells.append(_episode_values(run, env, claim.metric))
        else:
            found[seed] = cells
    return found


def _repeated_episodes(
    experiment: Experiment, claim: Claim, methods: Sequence[str], seeds: Sequence[int]
) -> bool:
    """Whether some policy's evaluation on the claim's cells, of the row's ``seeds``, was one episode
    repeated (a deterministic policy on an env whose resets are all alike, e.g. myoLegWalk-v0): its
    interval over episodes is then a point and says nothing about the spread."""
    for seed in seeds:
        for method in methods:
            for role, env in claim.cells:
                run = _run_for(experiment.runs, seed, method, role, env)
                result = run.evals.get(env) if run is not None and _current(run, env) else None
                if result is not None and len(result.episodes) > 1 and result.distinct_episodes == 1:
                    return True
    return False


def _is_for(run: RunRecord, method: str, role: str, env: str) -> bool:
    """Whether ``run`` is ``method``'s own run (no ablation variant) in the cell (``role``, ``env``); for
    ``sar@<variant>``, that ablation run of the target env (under ``seedN/ablations/<variant>/``)."""
    name, variant = _split(method)
    if variant:
        return run.method == name and run.variant == variant and run.role == "ablation" and role == "target"
    return (
        run.method == method and not run.variant and run.role == role
        and (role != "transfer" or run.config.env_id == env)
    )  # fmt: skip


def _run_for(runs: Sequence[RunRecord], seed: int, method: str, role: str, env: str) -> RunRecord | None:
    found = [run for run in runs if run.seed == seed and _is_for(run, method, role, env)]
    if len(found) > 1:
        raise SarError(
            f"two {display(method)} runs of seed {seed} in one experiment folder: "
            f"{', '.join(str(r.path) for r in found)}; keep one (other budgets go in a folder of their own)"
        )
    return found[0] if found else None


def _mean_over_cells(cells: list[np.ndarray]) -> float:
    return float(np.mean([c.mean() for c in cells]))


def _episode_bootstrap(cells: list[np.ndarray], reps: int = REPS, seed: int = 0) -> Estimate:
    """One policy's mean over its cells with a bootstrap interval over episodes (stratified by cell)."""
    rng = np.random.default_rng(seed)
    draws = np.mean([c[rng.integers(0, c.size, size=(reps, c.size))].mean(axis=1) for c in cells], axis=0)
    alpha = (1 - CONFIDENCE) / 2
    lo, hi = np.quantile(draws, [alpha, 1 - alpha])
    return Estimate(_mean_over_cells(cells), float(lo), float(hi), 1)


def _u(x: np.ndarray, y: np.ndarray) -> float:
    return float((x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum())


def _mann_whitney(x: np.ndarray, y: np.ndarray) -> float:
    """Exact one-sided Mann-Whitney p that ``x`` (SAR-RL's per-seed means) lies above ``y``: the share of
    all splits of the pooled values into groups of these sizes whose U (ties counting 1/2) is at least the
    observed one. By hand, because scipy's exact method ignores ties (three seeds at 0 against three at 0
    give p = 0.65 there, 1 here), and a few seeds make every split cheap to list."""
    pooled, k = np.concatenate([x, y]), len(x)
    observed = _u(x, y)
    splits = [np.array(c) for c in itertools.combinations(range(len(pooled)), k)]
    rest = [np.setdiff1d(np.arange(len(pooled)), c) for c in splits]
    at_least = sum(_u(pooled[c], pooled[r]) >= observed - 1e-9 for c, r in zip(splits, rest, strict=True))
    return at_least / len(splits)


def _paired_difference(a: list[np.ndarray], b: list[np.ndarray]) -> Estimate:
    """Mean of SAR-RL minus a baseline over the same episodes (paired by index), bootstrap over episodes."""
    return _episode_bootstrap([x - y for x, y in zip(a, b, strict=True)])


@dataclass(frozen=True)
class Comparison:
    """SAR-RL against one baseline on one claim."""

    baseline: str
    estimate: Estimate
    direction: Estimate
    """P(SAR-RL run > baseline run) with 2+ seeds (neutral 0.5), else the paired mean difference (0)."""
    per_seed: dict[int, float]
    p_value: float | None = None
    """The exact one-sided Mann-Whitney p of SAR-RL's per-seed means above the baseline's (2+ seeds)."""

    @property
    def neutral(self) -> float:
        return 0.5 if self.direction.n >= 2 else 0.0

    @property
    def sign(self) -> int:
        """+1: SAR-RL better (interval above neutral), -1: worse (below), 0: undecided."""
        if self.direction.lo > self.neutral:
            return 1
        if self.direction.hi < self.neutral:
            return -1
        return 0


@dataclass(frozen=True)
class ClaimRow:
    """One claim on one experiment folder."""

    claim: Claim
    experiment: str
    """The row's folder as shown: its name, budget and samples."""
    seeds: list[int]
    sar: Estimate
    sar_per_seed: dict[int, float]
    comparisons: list[Comparison]
    verdict: str
    folder: str = ""
    """The experiment folder's resolved path, to which another folder's ``superseded_by`` may point."""
    precisions: str = ""
    """The precisions the row's runs trained in (:func:`precisions_text`), ``precision bf16``."""

    def cells(self) -> dict[str, str]:
        """The row as text, for the page and for docs/results.md."""
        digits = {"distance_m": 2, "return": 0}.get(self.claim.metric, 3)
        against = "; ".join(
            f"{display(c.baseline)} {_format(c.estimate, digits)}"
            f"{', per seed ' + _per_seed_text(c.per_seed, digits) if len(c.per_seed) >= 2 else ''}"
            f" ({'P(SAR-RL better)' if c.direction.n >= 2 else 'difference'} "
            f"{_format(c.direction, 2 if c.direction.n >= 2 else digits)}"
            f"{'' if c.p_value is None else f', Mann-Whitney p {c.p_value:.2f}'})"
            for c in self.comparisons
        )
        return {
            "claim": self.claim.text,
            "paper": self.claim.paper,
            "experiment": self.experiment,
            "seeds": ("seed " if len(self.seeds) == 1 else "seeds ") + ", ".join(map(str, self.seeds)),
            "sar": f"{_format(self.sar, digits)}; per seed {_per_seed_text(self.sar_per_seed, digits)}",
            "baselines": against,
            "verdict": self.verdict,
            "precision": self.precisions,
        }


def run_precisions(experiment: Experiment, claim: Claim, method: str, seeds: Sequence[int]) -> set[str]:
    """The precisions ``method``'s runs on the claim's cells trained in, as their config.yaml records them
    (``not recorded``: a run made before the resolved precision was recorded, whose config says ``auto``).
    bf16 and fp32 have not been shown to train alike per sample (docs/performance.md), so rows say which."""
    return {
        precision_label(run.config.agent.precision)
        for s in seeds
        for role, env in claim.cells
        if (run := _run_for(experiment.runs, s, method, role, env)) is not None
    }


def precisions_text(
    experiment: Experiment, claim: Claim, methods: Sequence[str], seeds: Sequence[int]
) -> str:
    """``precision bf16`` when every method's runs share one, else each method's:
    ``precision SAR-RL bf16+fp32, RL-E2E bf16``."""
    per = {m: run_precisions(experiment, claim, m, seeds) for m in methods}
    every = set().union(*per.values())
    if len(every) == 1:
        return "precision " + next(iter(every))
    return "precision " + ", ".join(f"{display(m)} {'+'.join(sorted(p)) or '?'}" for m, p in per.items())


def seed_list_text(seeds: Sequence[int]) -> str:
    """``seed 2`` / ``seeds 1, 2``: the seeds a verdict names as left out."""
    return ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(map(str, seeds))


def _per_seed_text(per_seed: dict[int, float], digits: int) -> str:
    """Per-seed means in seed order, as every row lists them (SAR-RL's, and each baseline's with 2+ seeds)."""
    return ", ".join(f"{v:.{digits}f}" for _, v in sorted(per_seed.items()))


def _format(estimate: Estimate, digits: int) -> str:
    """``value [lo, hi]``, with "over episodes" when the interval is one seed's (over its episodes)."""
    text = f"{estimate.value:.{digits}f} [{estimate.lo:.{digits}f}, {estimate.hi:.{digits}f}]"
    return text + (" over episodes" if estimate.n < 2 else "")


def compare(name: str, first: dict[int, list[np.ndarray]], second: dict[int, list[np.ndarray]]) -> Comparison:
    """``first`` (SAR-RL's per-seed cells) against ``second`` (``name``'s, on the same seeds): with 2+ seeds
    P(a ``first`` run beats a ``second`` run) with the exact Mann-Whitney p of the per-seed means; with one
    seed the paired difference over the same episodes."""
    seeds = sorted(first)
    per_seed = {s: _mean_over_cells(second[s]) for s in seeds}
    if len(seeds) < 2:
        return Comparison(
            name, _estimate(second), _paired_difference(first[seeds[0]], second[seeds[0]]), per_seed
        )
    x = np.array([[_mean_over_cells(first[s])] for s in seeds])
    y = np.array([[per_seed[s]] for s in seeds])
    direction = probability_of_improvement(x, y)
    return Comparison(name, _estimate(second), direction, per_seed, _mann_whitney(x.ravel(), y.ravel()))


def _estimate(by_seed: dict[int, list[np.ndarray]]) -> Estimate:
    if len(by_seed) >= 2:
        return bootstrap_mean([_mean_over_cells(c) for _, c in sorted(by_seed.items())])
    (cells,) = by_seed.values()
    return _episode_bootstrap(cells)


def _size_holds(claim: Claim, sar: Estimate, comparisons: list[Comparison]) -> bool:
    if claim.kind == "threshold":
        below = all(c.estimate.hi < claim.baselines_below for c in comparisons)
        return sar.lo > claim.sar_at_least and below
    if claim.kind == "direction":
        return True
    if claim.kind == "ratio":  # a baseline at 0 meets any ratio; SAR-RL at 0 none
        return sar.value > 0 and all(
            sar.value >= claim.ratio * max(c.estimate.value, 0.0) for c in comparisons
        )
    # SAR-RL's interval reaching the paper's SAR-RL value and lying wholly above the paper's baseline value
    reaches = sar.hi >= claim.sar_value and sar.lo > claim.baseline_value
    return reaches and all(c.estimate.lo <= claim.baseline_value for c in comparisons)


def verdict(claim: Claim, sar: Estimate, comparisons: list[Comparison]) -> str:
    """The verdict in words, by the rule in this module's docstring (docs/results.md)."""
    if sar.n == 2:
        return "no verdict yet: 2 seeds (the plan needs 3, or 1 marked as one)"
    signs = {c.sign for c in comparisons}
    if -1 in signs:
        words = "contradicted"
    elif signs == {1}:
        words = "reproduced" if _size_holds(claim, sar, comparisons) else "direction reproduced, size not"
    else:
        words = "not reproduced at this budget"
    # one seed compares two policies, not two methods: seeds of one method have differed by more (0.28 and
    # 0.37 on Reorient100) than the methods' policies do
    return words + (" (one seed)" if sar.n < 2 else "")


def evaluate_claim(claim: Claim, experiment: Experiment) -> ClaimRow | None:
    """The claim on ``experiment`` (None when it is not this claim's recipe or lacks SAR-RL or every
    baseline on the claim's cells)."""
    if experiment.recipe != claim.recipe:
        return None
    found = {"sar": _runs(experiment, claim, "sar")}
    if not found["sar"]:
        return None
    for baseline in claim.baselines:
        if _has_runs(experiment, claim, baseline):  # realobjs folders have no RL+Curr: not a missing one
            found[baseline] = _runs(experiment, claim, baseline)  # finished, current seeds: maybe none yet
    if len(found) == 1:
        return None
    # no row until every method the folder has finished a common seed (RL+Curr still training: no verdict
    # on "both baselines below 20%" from RL-E2E alone)
    seeds = sorted(set.intersection(*(set(v) for v in found.values())))
    if not seeds:
        return None
    sar = {s: found["sar"][s] for s in seeds}
    comparisons = []
    for baseline, runs in list(found.items())[1:]:
        base = {s: runs[s] for s in seeds}
        comparisons.append(compare(baseline, sar, base))
    estimate = _estimate(sar)
    name = experiment.root.name  # a copied folder's name (docs/results/reorient-quick-realobjs), or:
    if name in (experiment.preset, experiment.recipe):
        name = f"{experiment.recipe} / {experiment.preset}"
    feeding = {  # the envs the SAR-RL runs this row's numbers come from were trained on
        run.config.env_id
        for s in seeds
        for role, env in claim.cells
        if (run := _run_for(experiment.runs, s, "sar", role, env)) is not None
    }
    variants = {""} | {_split(b)[1] for b in claim.baselines}  # a changed SAR-RL's budget must match too
    samples = sorted(
        {
            r["samples_total"]
            for r in experiment.rows
            if r["method"] == "sar" and r["variant"] in variants and r["seed"] in seeds
            and r["trained_on"] in feeding
        }
    )  # fmt: skip
    if samples:
        budget = f"{samples[0]:,}" if len(samples) == 1 else f"{samples[0]:,} to {samples[-1]:,} (mixed)"
        name += f", {experiment.preset}: {budget} samples"
    per_seed = {s: _mean_over_cells(c) for s, c in sar.items()}
    judged = verdict(claim, estimate, comparisons)
    everyone = set().union(*found.values())
    left_out = {display(m): sorted(everyone - set(v)) for m, v in found.items()}
    if any(left_out.values()):
        judged += "; left out of the row, as some method lacks them: " + ", ".join(
            f"{name} has no finished, evaluated {seed_list_text(gone)}"
            for name, gone in left_out.items()
            if gone
        )
    if _repeated_episodes(experiment, claim, ["sar", *[c.baseline for c in comparisons]], seeds):
        judged += "; each evaluation was one episode repeated (identical resets), so its interval is a point"
    methods = ["sar", *[c.baseline for c in comparisons]]
    return ClaimRow(
        claim,
        name,
        seeds,
        estimate,
        per_seed,
        comparisons,
        judged,
        str(experiment.root.resolve()),
        precisions_text(experiment, claim, methods, seeds),
    )


def claims_table(experiments: Sequence[Experiment]) -> list[ClaimRow]:
    """Every claim on every experiment folder that can test it, in the order of :data:`CLAIMS`."""
    rows = []
    for claim in CLAIMS:
        for experiment in experiments:
            row = evaluate_claim(claim, experiment)
            if row is not None:
                rows.append(row)
    return rows


def split_superseded(
    rows: Sequence[ClaimRow], experiments: Sequence[Experiment]
) -> tuple[list[ClaimRow], list[ClaimRow]]:
    """The rows that stand, and the earlier ones they replace: a row of a folder whose experiment.json says
    ``superseded_by: F`` (a folder beside it: ``Path(folder).parent / F``) goes to the second list once F, or
    a folder F is in turn superseded by, has a row for the same claim (decided before the campaign's 3-seed
    numbers: its folders replace the single-seed runs made before it, docs/results.md). Until then the
    earlier row stands. A folder naming itself, or a cycle of them, is refused."""
    later: dict[str, str] = {}
    for e in experiments:
        if e.superseded_by:
            target = str((e.root.parent / e.superseded_by).resolve())
            if target == str(e.root.resolve()):
                raise SarError(f"{e.root}/experiment.json: superseded_by names the folder itself; remove it")
            later[str(e.root.resolve())] = target
    for start in later:  # a chain must end: A -> B -> A would move both rows out of the table
        seen, at = [start], later[start]
        while at in later:
            if at in seen:
                raise SarError(
                    "experiment.json superseded_by forms a cycle: " + " -> ".join([*seen, at])
                    + "; one of them must name none"
                )  # fmt: skip
            seen.append(at)
            at = later[at]
    have = {(r.folder, r.claim.key) for r in rows}

    def replaced(row: ClaimRow) -> bool:
        at = later.get(row.folder)
        while at is not None:
            if (at, row.claim.key) in have:
                return True
            at = later.get(at)
        return False

    standing: list[ClaimRow] = []
    earlier: list[ClaimRow] = []
    for row in rows:
        (earlier if replaced(row) else standing).append(row)
    return standing, earlier


def untested(rows: Sequence[ClaimRow]) -> list[Claim]:
    """The claims no experiment folder could test yet."""
    tested = {r.claim.key for r in rows}
    return [c for c in CLAIMS if c.key not in tested]


RULE = (
    "Verdict rule (decided before the campaign's numbers, made precise on 2026-12-17 before its 3-seed "
    "numbers; docs/results.md): reproduced = the intervals meet the claim as stated and SAR-RL is better; "
    "direction reproduced, size not = SAR-RL is better but the stated size is not met; not reproduced at "
    "this budget = the comparison is undecided; contradicted = a baseline is better. Better: with 3+ seeds, "
    "the 95% interval of P(a SAR-RL run beats a baseline run) (rliable) lies above 0.5; with one seed, the "
    "95% paired-bootstrap interval of the difference of means over the same evaluation episodes lies above "
    "0; with 2 seeds there is no verdict. Means over seeds with a 95% bootstrap interval over seeds; one "
    "seed's mean with a 95% bootstrap interval over its episodes. A one-seed verdict (marked) compares two "
    "policies, not two methods: two seeds of one method have differed by more than that. Every method of a "
    "row is compared on the same seeds; a seed some method lacks is left out and named. With 3 seeds an "
    "interval over seeds spans about their range, and P(SAR-RL better) lies above 0.5 already with 8 of 9 "
    "pairs won, whose exact one-sided Mann-Whitney p is 0.10: that p, of the per-seed means, stands beside "
    "it. Size: thresholds by the intervals' bounds; ratios by the means, SAR-RL's above 0 (a baseline at or "
    "below 0 meets any ratio); "
    "distances by SAR-RL's interval reaching the paper's SAR-RL value while lying wholly above the paper's "
    "baseline value, and each baseline's reaching down to its paper value. Unstable episodes count as "
    "failures, with no credit for distance (0 m, or less if walked backwards)."
)


HEADERS = {
    "headline": ("SAR-RL [95% CI]", "baselines [95% CI]"),
    "ablation": ("SAR-RL as shipped [95% CI]", "SAR-RL changed in one thing [95% CI]"),
}


def _then(text: str) -> str:
    return f"; {text}" if text else ""


def _markdown_table(rows: Sequence[ClaimRow], group: str = "headline") -> str:
    sar, against = HEADERS[group]
    head = f"| claim | paper | ours: folder, budget (seeds) | {sar} | {against} | verdict |"
    lines = [head, "|---|---|---|---|---|---|"]
    for row in rows:
        c = row.cells()
        lines.append(
            f"| {c['claim']} | {c['paper']} | {c['experiment']} ({c['seeds']}){_then(c['precision'])} "
            f"| {c['sar']} | {c['baselines']} | {c['verdict']} |"
        )
    return "\n".join(lines)


EARLIER = (
    "Earlier runs, replaced by a later folder's row for the same claim (their experiment.json names it: "
    "superseded_by); kept for the record, not for the verdicts:"
)
ABLATIONS = (
    "The ablations (campaign item 4, planned in docs/results.md before their numbers): SAR-RL as shipped "
    "(phi 0.66, the space-correct decoding, the fitted SAR) against SAR-RL changed in one thing, trained on "
    "the same seeds from the same play runs and recordings, at the same budget, on the same evaluation "
    "episodes. The rule above, with the changed run in the baseline's place; these claims state a direction "
    "only, so reproduced = the shipped runs are better, contradicted = the changed ones are. The paper's "
    "numbers are read off its appendix figures, at its own budget, and are not tested as sizes."
)


def in_group(rows: Sequence[ClaimRow], group: str) -> list[ClaimRow]:
    """The rows of one group of claims ('headline' or 'ablation')."""
    return [r for r in rows if r.claim.group == group]


UNTESTED = {
    "headline": "no results folder has finished, evaluated runs of SAR-RL and each baseline on a common seed",
    "ablation": "no results folder has finished, evaluated runs of SAR-RL as shipped and of the changed "
    "SAR-RL on a common seed",
}


def _untested_text(claims: Sequence[Claim], group: str) -> str:
    return f"Not tested yet ({UNTESTED[group]}): " + "; ".join(c.text for c in claims) + ".\n"


def as_markdown(rows: Sequence[ClaimRow], earlier: Sequence[ClaimRow] = ()) -> str:
    """The claims table as Markdown (docs/results.md), with the rule under it, the earlier rows
    (:func:`split_superseded`) in a table of their own after it, then the ablation claims' table."""
    missing = untested([*rows, *earlier])
    text = _markdown_table(in_group(rows, "headline")) + "\n\n" + RULE + "\n"
    if before := in_group(earlier, "headline"):
        text += "\n" + EARLIER + "\n\n" + _markdown_table(before) + "\n"
    if headline := [c for c in missing if c.group == "headline"]:
        text += "\n" + _untested_text(headline, "headline")
    text += "\n" + ABLATIONS + "\n"
    if ablations := in_group(rows, "ablation"):
        text += "\n" + _markdown_table(ablations, "ablation") + "\n"
    if before := in_group(earlier, "ablation"):
        text += "\n" + EARLIER + "\n\n" + _markdown_table(before, "ablation") + "\n"
    if ablation := [c for c in missing if c.group == "ablation"]:
        text += "\n" + _untested_text(ablation, "ablation")
    return text


def document(experiments: Sequence[Experiment]) -> str:
    """What ``sar claims`` prints and writes into a document: :func:`as_markdown` of the rows that stand and
    the earlier ones, then the learners' table (:mod:`sar.report.learners`) where two folders pair."""
    from sar.report import learners  # it builds on this module

    text = as_markdown(*split_superseded(claims_table(experiments), experiments))
    return (text + "\n" + learners.as_markdown(*learners.learner_rows(experiments))).rstrip()


def page_rows(rows: Sequence[ClaimRow]) -> list[dict[str, Any]]:
    return [r.cells() for r in rows]


BLOCK_BEGIN = "<!-- sar claims: begin -->"
BLOCK_END = "<!-- sar claims: end -->"
"""The lines around the table in a document that ``sar claims RESULTS --into FILE`` keeps up to date."""


def into_document(text: str, table: str, where: str) -> str:
    """``text`` with the lines between :data:`BLOCK_BEGIN` and :data:`BLOCK_END` replaced by ``table``
    (``where``: the document's name, for the error).

    Raises:
        SarError: the document has no such block, or more than one.
    """
    lines = text.splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.strip() == BLOCK_BEGIN]
    ends = [i for i, line in enumerate(lines) if line.strip() == BLOCK_END]
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        found = f"found {len(begins)} and {len(ends)}" + (
            ", the end first" if len(begins) == len(ends) == 1 else ""
        )
        raise SarError(
            f"{where} needs one claims block, a line {BLOCK_BEGIN} then a line {BLOCK_END} where the table "
            f"goes ({found})"
        )
    block = table.rstrip("\n") + "\n"
    return "".join([*lines[: begins[0] + 1], block, *lines[ends[0] :]])
