"""The paper's figures from an experiment's runs, as PNG and SVG: learning curves, zero-shot bars,
distance per terrain, VAF curve, and rliable's aggregate scores.

Colours follow the paper: SAR-RL blue, RL+Curr orange, RL-E2E green. Every figure says how many seeds it
shows; bands and error bars are 95% bootstrap intervals over seeds (:mod:`sar.report.stats`).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sar.evaluate import EvalResult
from sar.report.collect import Experiment, RunRecord
from sar.report.stats import bootstrap_mean, curve_band, iqm, probability_of_improvement
from sar.robots import is_dense
from sar.tasks import Metric, task_for_env

COLOURS = {"sar": "tab:blue", "curr": "tab:orange", "e2e": "tab:green", "play": "0.45"}
LABELS = {"sar": "SAR-RL", "curr": "RL+Curr", "e2e": "RL-E2E", "play": "play"}
ORDER = ("sar", "curr", "e2e")
GRID_POINTS = 60


@dataclass(frozen=True)
class Figure:
    """A saved figure: ``path`` is the PNG, an SVG lies beside it."""

    key: str
    title: str
    path: Path
    caption: str


@dataclass(frozen=True)
class Missing:
    """A figure that could not be made from these runs, and why."""

    key: str
    title: str
    why: str


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "sar"  # the same ids in each SVG made of the same data
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path) -> Path:
    """PNG and SVG, both the same bytes when made again from the same runs (no date in the SVG, fixed ids),
    so a remade report changes only the figures whose data changed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    fig.savefig(path.with_suffix(".svg"), metadata={"Date": None})
    pyplot().close(fig)
    return path


def seeds_text(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def metric_label(metric: Metric, source: str) -> tuple[str, str]:
    """(eval column, axis label) of a task's headline metric in evals.csv or metrics.csv."""
    if metric is Metric.SUCCESS_FINAL and source == "eval":
        return ("eval/success_final", "success rate (solved at the final step)")
    if metric.is_success:  # training episodes record success at any step only
        return (f"{source}/success_any", "success rate (solved at any step)")
    if metric is Metric.DISTANCE and source == "eval":
        return ("eval/distance_m", "distance walked forward (m)")
    return (f"{source}/return", "episode return")


def _curve(run: RunRecord, metric: Metric) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(samples from play's start, metric, source) of one run: its evaluations, else its training episodes."""
    for source, rows in (("eval", run.curve), ("train", run.metrics)):
        column, _ = metric_label(metric, source)
        points = [(float(r["step"]), float(r[column])) for r in rows if r.get(column) not in (None, "")]
        if len(points) >= 2:
            x, y = np.array(points).T
            return x + run.play_steps, y, source
    return None


def _on_grid(curves: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Training-episode curves are logged at different steps per seed: put them on one shared grid."""
    lo = max(float(x[0]) for x, _ in curves)
    hi = min(float(x[-1]) for x, _ in curves)
    grid = np.linspace(lo, hi, GRID_POINTS) if hi > lo else np.array([lo])
    return [(grid, np.interp(grid, x, y)) for x, y in curves]


def learning_curves(
    experiment: Experiment, env_id: str, runs: list[RunRecord], path: Path, *, by_return: bool = False
) -> Figure:
    """Mean and 95% band over seeds per method, against samples counted from the start of play; of the
    task's headline metric, or of the episode return (``by_return``)."""
    plt = pyplot()
    metric = Metric.RETURN if by_return else task_for_env(env_id).metric
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    sources, seeds = set(), 0
    for method in ORDER:
        curves = [c for r in runs if r.method == method and (c := _curve(r, metric)) is not None]
        if not curves:
            continue
        sources |= {s for _, _, s in curves}
        same_steps = all(s == "eval" for _, _, s in curves)
        pairs = [(x, y) for x, y, _ in curves]
        x, mean, lo, hi = curve_band(pairs if same_steps else _on_grid(pairs))
        seeds = max(seeds, len(curves))
        label = f"{LABELS[method]} ({seeds_text(len(curves))})"
        ax.plot(x / 1e3, mean, color=COLOURS[method], label=label, marker="." if same_steps else None)
        if len(curves) > 1:
            ax.fill_between(x / 1e3, lo, hi, color=COLOURS[method], alpha=0.2, lw=0)
    source = "evaluations during training" if sources == {"eval"} else "training episodes (last 100)"
    ax.set_xlabel("samples counted from the start of play (thousands)")
    ax.set_ylabel(metric_label(metric, "eval" if sources == {"eval"} else "train")[1])
    if metric.is_success:
        ax.set_ylim(0, 1)
    ax.set_title(f"{task_for_env(env_id).name}: {source}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    caption = (
        f"Learning curves on {env_id} ({source}); mean over seeds, band: 95% bootstrap interval "
        f"(shown with 2+ seeds). SAR-RL and RL+Curr start after their play run's samples."
    )
    key, title = f"curves-{env_id}", f"Learning curves, {env_id}"
    if by_return:
        key, title = f"{key}-return", f"{title}: return"
        caption += (
            " Return of the dense reward (minus the rotation distance to the goal in radians, summed over "
            "the episode's steps): it shows progress that the success rate does not yet."
        )
    return Figure(key, title, save_figure(fig, path), caption)


Series = tuple[str, str, list[dict[str, EvalResult]]]
"""(label, colour, one {eval env: evaluation} per seed)."""


Measure = Callable[[EvalResult], float]


def bar_panels(metric: Metric) -> list[tuple[str, Measure]]:
    """The panels of a bar figure: a success task gets success at any step and at the final step side by
    side (the claims table scores both: a policy can touch the goal often yet rarely hold it), the others
    their headline metric."""
    if metric.is_success:
        return [
            ("solved at any step", lambda r: r.success_any),
            ("solved at the final step", lambda r: r.success_final),
        ]
    return [(metric_label(metric, "eval")[1], EvalResult.headline)]


def _bar_panel(ax: Any, series: list[Series], envs: list[str], measure: Measure, metric: Metric) -> int:
    """One panel of :func:`bars`; returns the most seeds behind a bar."""
    width = 0.8 / max(len(series), 1)
    n_max = 0
    for i, (label, colour, per_seed) in enumerate(series):
        values = [[measure(d[e]) for d in per_seed if e in d] for e in envs]
        estimates = [bootstrap_mean(v) if v else None for v in values]
        xs = np.arange(len(envs)) + (i - (len(series) - 1) / 2) * width
        heights = [e.value if e else np.nan for e in estimates]
        errors = np.array([[e.value - e.lo, e.hi - e.value] if e else [0, 0] for e in estimates]).T
        n = max((e.n for e in estimates if e), default=0)
        n_max = max(n_max, n)
        drawn = ax.bar(xs, heights, width, yerr=errors if n > 1 else None, capsize=3, color=colour,
                       label=f"{label} ({seeds_text(n)})")  # fmt: skip
        # the value on each bar: a success rate of 0 is otherwise a blank plot that looks broken
        shape = "{:.3f}" if metric.is_success else "{:,.0f}"
        shown = [shape.format(h) if np.isfinite(h) else "" for h in heights]
        ax.bar_label(drawn, shown, fontsize=7, padding=2)
    ax.set_xticks(np.arange(len(envs)), [task_for_env(e).name for e in envs])
    ax.grid(axis="y", alpha=0.3)
    return n_max


def bars(series: list[Series], envs: list[str], path: Path, *, title: str, key: str) -> Figure:
    """Grouped bars: eval envs as groups, one bar per series, mean over seeds with 95% bootstrap errors;
    one panel per measure of :func:`bar_panels`."""
    plt = pyplot()
    metric = task_for_env(envs[0]).metric
    panels = bar_panels(metric)
    size = ((2.2 + 1.5 * len(envs) + 0.3 * len(series)) * (1 + 0.6 * (len(panels) - 1)), 4)
    fig, axes = plt.subplots(1, len(panels), figsize=size, sharey=True, squeeze=False)
    n_max = 0
    for ax, (panel, measure) in zip(axes[0], panels, strict=True):
        n_max = max(n_max, _bar_panel(ax, series, envs, measure, metric))
        if metric.is_success:
            ax.set_ylim(0, 1)
            ax.set_title(panel, fontsize=9)
    axes[0][0].set_ylabel("success rate" if metric.is_success else panels[0][0])
    axes[0][-1].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    caption = f"{title}: mean over {seeds_text(n_max)} each; error bars: 95% bootstrap interval (2+ seeds)."
    if len(panels) > 1:
        caption += " Left: success at any step of the episode; right: at its final step."
    return Figure(key, title, save_figure(fig, path), caption)


def scores_of(runs: list[RunRecord]) -> list[dict[str, EvalResult]]:
    return [dict(r.evals) for r in runs]


def score_bars(experiment: Experiment, runs: list[RunRecord], path: Path, *, title: str, key: str) -> Figure:
    """Final score per evaluation env and method: mean over seeds with 95% bootstrap error bars."""
    envs = list(dict.fromkeys(env for r in runs for env in r.evals))
    series = [
        (LABELS[m], COLOURS[m], scores_of([r for r in runs if r.method == m]))
        for m in ORDER
        if any(r.method == m for r in runs)
    ]
    return bars(series, envs, path, title=title, key=key)


def contributions(runs: list[RunRecord], path: Path) -> Figure:
    """Heat map: each synergy's share of the mean |a_N| at each evaluation, averaged over seeds (paper,
    figure "Relative contribution of synergies over 100 object training")."""
    plt = pyplot()
    steps = set.intersection(*[{int(r["step"]) for r in run.contributions} for run in runs])
    xs = sorted(steps)
    columns = [k for k in runs[0].contributions[0] if k != "step"]
    table = np.mean(
        [
            [[float(r[k]) for k in columns] for r in run.contributions if int(r["step"]) in steps]
            for run in runs
        ],
        axis=0,
    ).T  # synergies x evaluations
    fig, ax = plt.subplots(figsize=(7, 0.22 * len(columns) + 1.6))
    image = ax.imshow(table, aspect="auto", cmap="viridis", interpolation="nearest")
    ticks = np.linspace(0, len(xs) - 1, min(len(xs), 8)).round().astype(int)
    ax.set_xticks(ticks, [f"{(xs[i] + runs[0].play_steps) / 1e3:.0f}k" for i in ticks])
    ax.set_yticks(range(len(columns)), [c.removeprefix("synergy_") for c in columns], fontsize=7)
    ax.set_xlabel("samples counted from the start of play")
    ax.set_ylabel("synergy")
    fig.colorbar(image, ax=ax, label="share of mean |a_N|")
    ax.set_title(f"Relative contribution of synergies, SAR-RL on {runs[0].config.env_id} "
                 f"({seeds_text(len(runs))})", fontsize=10)  # fmt: skip
    caption = (
        "Each synergy's share of the policy's mean absolute synergistic action over the evaluation "
        "rollouts during training (columns sum to 1); mean over seeds."
    )
    return Figure("contributions", "Synergy contributions over training", save_figure(fig, path), caption)


def vaf_curve(experiment: Experiment, path: Path) -> Figure:
    """Cumulative variance of the play activations explained by k synergies, per seed (appendix figure)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4))
    chosen = set()
    for seed, fit in sorted(experiment.fits.items()):
        vaf = np.asarray(fit["vaf_curve"], dtype=float)
        ax.plot(
            np.arange(1, vaf.size + 1), vaf, marker=".", ms=3, label=f"seed {seed} ({fit['frames']} frames)"
        )
        chosen.add(int(fit["n_synergies"]))
    ax.axhline(0.8, color="0.5", ls="--", lw=1, label="VAF 0.8")
    for n in chosen:
        ax.axvline(n, color="0.3", ls=":", lw=1, label=f"N = {n} used")
    ax.set_xlabel("number of synergies")
    ax.set_ylabel("variance accounted for (fraction)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"VAF of the play activations ({seeds_text(len(experiment.fits))})", fontsize=10)
    caption = (
        "Proportion of variance of the play policy's recorded activations (muscle activations; the applied "
        "actions for the robots) explained by k PCA synergies."
    )
    return Figure("vaf", "Number of synergies: VAF", save_figure(fig, path), caption)


def fitted_seeds(experiment: Experiment) -> list[tuple[int, Path]]:
    """(seed, synergies folder) of the seeds whose fit and recording are both here (a run's synergies/ folder
    with synergies.npz and activations.npz), in seed order."""
    from sar.activations import RECORDING_FILE

    found = []
    for seed in sorted(experiment.fits):
        folder = experiment.root / f"seed{seed}" / "synergies"
        if (folder / "synergies.npz").is_file() and (folder / RECORDING_FILE).is_file():
            found.append((seed, folder))
    return found


def across_seeds_table(seeds: list[tuple[int, Path]]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sar.synergy_match.vaf_tables` of the seeds' fits and recordings (:func:`fitted_seeds`): each
    seed's recording by each seed's synergy span, and by each seed's N most varying muscles (the null)."""
    from sar.activations import RECORDING_FILE, ActivationSet
    from sar.synergies import SynergyBasis
    from sar.synergy_match import vaf_tables

    bases = [SynergyBasis.load(folder / "synergies.npz") for _, folder in seeds]
    frames = [ActivationSet.load(folder / RECORDING_FILE).frames for _, folder in seeds]
    return vaf_tables(bases, frames)


def synergies_across_seeds(experiment: Experiment, seeds: list[tuple[int, Path]], path: Path) -> Figure:
    """How much of each seed's play recording each seed's synergy span explains, beside the span of that
    seed's most varying muscles (:func:`across_seeds_table`, docs/synergies.md): do the seeds find one
    structure?"""
    plt = pyplot()
    spans, most = across_seeds_table(seeds)
    names = [f"seed {seed}" for seed, _ in seeds]
    fig, axes = plt.subplots(1, 2, figsize=(1.6 * len(seeds) + 4.4, 0.6 * len(seeds) + 2.0), sharey=True)
    for ax, table, title in (
        (axes[0], spans, "by each seed's synergies"),
        (axes[1], most, "by each seed's most varying muscles"),
    ):
        image = ax.imshow(table, cmap="viridis", vmin=0, vmax=1)
        for (i, j), value in np.ndenumerate(table):
            ax.text(
                j, i, f"{value:.2f}", ha="center", va="center", color="w" if value < 0.6 else "k", fontsize=9
            )
        ax.set_xticks(range(len(names)), names, fontsize=8)
        ax.set_title(title, fontsize=9)
    axes[0].set_yticks(range(len(names)), names, fontsize=8)
    axes[0].set_ylabel("play recording of")
    fig.colorbar(image, ax=axes[1], label="VAF (centred)")
    fig.suptitle(f"Synergies across seeds ({seeds_text(len(seeds))})", fontsize=10)
    caption = (
        "The share of each seed's play recording (its variance about its own mean) that each seed's synergy "
        "span explains (left; its own fit on the diagonal), and that the axes of the N muscles varying most "
        "in each seed's recording explain (right: which muscles move, nothing of how they move together; "
        "N its synergies). A left cell no higher than the right one beside it says the seeds share no "
        "synergy beyond which muscles they use (`sar compare` pairs the patterns too; docs/synergies.md)."
    )
    return Figure("synergies-across-seeds", "Synergies across seeds", save_figure(fig, path), caption)


def aggregate_scores(
    experiment: Experiment, runs: list[RunRecord], path: Path
) -> tuple[Figure, list[dict[str, str]]]:
    """rliable: interquartile mean over runs and eval envs per method, and P(SAR-RL > baseline)."""
    plt = pyplot()
    envs = sorted({env for r in runs for env in r.evals})
    scores = {}
    for method in ORDER:
        mine = [r for r in runs if r.method == method and all(env in r.evals for env in envs)]
        if mine:
            scores[method] = np.array([[r.evals[env].headline() for env in envs] for r in mine])
    table: list[dict[str, str]] = []
    estimates = iqm(scores)
    for method, est in estimates.items():
        table.append({"statistic": f"IQM, {LABELS[method]}", "value": est.format(), "runs": str(est.n)})
    improvements = {}
    if "sar" in scores:
        for other in (m for m in scores if m != "sar"):
            est = probability_of_improvement(scores["sar"], scores[other])
            improvements[other] = est
            table.append(
                {"statistic": f"P(SAR-RL > {LABELS[other]})", "value": est.format(), "runs": str(est.n)}
            )
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    for i, (method, est) in enumerate(estimates.items()):
        axes[0].errorbar(est.value, i, xerr=[[est.value - est.lo], [est.hi - est.value]], fmt="o",
                         color=COLOURS[method], capsize=4)  # fmt: skip
    axes[0].set_yticks(range(len(estimates)), [LABELS[m] for m in estimates])
    axes[0].set_xlabel("interquartile mean of final score over runs x eval envs")
    for i, (other, est) in enumerate(improvements.items()):
        axes[1].errorbar(est.value, i, xerr=[[est.value - est.lo], [est.hi - est.value]], fmt="o",
                         color=COLOURS[other], capsize=4)  # fmt: skip
    axes[1].set_yticks(range(len(improvements)), [f"SAR-RL > {LABELS[m]}" for m in improvements])
    axes[1].axvline(0.5, color="0.6", ls="--", lw=1)
    axes[1].set_xlim(0, 1)
    axes[1].set_xlabel("probability of improvement")
    n = min((e.n for e in estimates.values()), default=0)
    fig.suptitle(f"rliable aggregates over {len(envs)} eval envs, {seeds_text(n)} per method; 95% stratified "
                 "bootstrap intervals", fontsize=10)  # fmt: skip
    caption = "IQM and probability of improvement (rliable); with one seed the intervals collapse to points."
    return Figure("aggregate", "Aggregate scores (rliable)", save_figure(fig, path), caption), table


def all_figures(
    experiment: Experiment, out: Path
) -> tuple[list[Figure], list[Missing], list[dict[str, str]]]:
    """Every figure these runs allow, what is missing and why, and the aggregate statistics table."""
    figures: list[Figure] = []
    missing: list[Missing] = []
    stats: list[dict[str, str]] = []

    def attempt(key: str, title: str, make: Callable[[], Any], why_not: str | None) -> Any:
        """The figure ``make`` draws (kept in ``figures``), or ``why_not`` as a missing piece."""
        if why_not:
            missing.append(Missing(key, title, why_not))
            return None
        made = make()
        figures.append(made[0] if isinstance(made, tuple) else made)
        return made

    targets = experiment.runs_of("target")
    compared = [r for r in experiment.runs if r.role in ("target", "transfer")]  # not play, not ablations
    for env_id in sorted({r.config.env_id for r in compared}):
        runs = [r for r in compared if r.config.env_id == env_id]
        logged = any(len(r.metrics) >= 2 or len(r.curve) >= 2 for r in runs)
        attempt(
            f"curves-{env_id}", f"Learning curves, {env_id}",
            lambda env_id=env_id, runs=runs: learning_curves(
                experiment, env_id, runs, out / f"curves-{env_id}.png"
            ),
            None if logged else "no run logged 2+ rows of metrics yet",
        )  # fmt: skip
        if logged and task_for_env(env_id).metric.is_success and is_dense(env_id):
            attempt(
                f"curves-{env_id}-return", f"Learning curves, {env_id}: return",
                lambda env_id=env_id, runs=runs: learning_curves(
                    experiment, env_id, runs, out / f"curves-{env_id}-return.png", by_return=True
                ),
                None,
            )  # fmt: skip
    evaluated = [r for r in targets if r.evals]
    zero_shot = {e for r in evaluated for e in r.evals} - {r.config.env_id for r in evaluated}
    attempt(
        "zero-shot", "Final and zero-shot scores" if zero_shot else "Final scores",
        lambda: score_bars(experiment, evaluated, out / "zero-shot.png", key="zero-shot",
                           title="Trained env and zero-shot envs" if zero_shot else "Final scores"),
        None if evaluated else "no target-task run has been evaluated yet (eval/<env>.json)",
    )  # fmt: skip
    transfers = [r for r in experiment.runs_of("transfer") if r.evals]
    if experiment.runs_of("transfer") or experiment.recipe == "locomotion":
        attempt(
            "transfer", "Few-shot transfer per env",
            lambda: score_bars(experiment, transfers, out / "transfer.png",
                               title="Few-shot transfer (per terrain / object set)", key="transfer"),
            None if transfers else "no transfer run has been evaluated yet",
        )  # fmt: skip
    attempt(
        "vaf", "Number of synergies: VAF", lambda: vaf_curve(experiment, out / "vaf.png"),
        None if experiment.fits else "no synergies/fit.json (SAR-RL not run, or its fit not done)",
    )  # fmt: skip
    if len(seeds := fitted_seeds(experiment)) >= 2:
        attempt(
            "synergies-across-seeds", "Synergies across seeds",
            lambda: synergies_across_seeds(experiment, seeds, out / "synergies-across-seeds.png"), None,
        )  # fmt: skip
    used = [r for r in targets if r.method == "sar" and r.contributions]
    attempt(
        "contributions", "Synergy contributions over training",
        lambda: contributions(used, out / "contributions.png"),
        None if used else "no SAR-RL run with evaluations during training (contributions.csv; the preset's "
        "curve_every, or --eval-every)",
    )  # fmt: skip
    seed_dirs = sorted({r.path.parent for r in experiment.runs_of("play")})
    poses = [p for d in seed_dirs for p in sorted((d / "synergies").glob("poses*.png"))]
    for i, image in enumerate(poses):
        target = out / f"poses-{i}.png"
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(image, target)
        where = image.relative_to(experiment.root)
        caption = f"{where}: the body held at decode(z) with one synergy swept (sar poses)."
        figures.append(Figure(f"poses-{i}", "What each synergy does", target, caption))
    if experiment.fits and not poses:
        basis = (seed_dirs[0] if seed_dirs else experiment.root / "seed0") / "synergies"
        how = f"`sar poses {basis}/synergies.npz --task <play env> -o {basis}/poses.png`"
        missing.append(
            Missing("poses", "What each synergy does", f"no synergies/poses.png; make it with {how}")
        )
    result = attempt(
        "aggregate", "Aggregate scores (rliable)",
        lambda: aggregate_scores(experiment, evaluated, out / "aggregate.png"),
        None if evaluated else "no evaluated target-task runs",
    )  # fmt: skip
    if result:
        stats = result[1]
    return figures, missing, stats
