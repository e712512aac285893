"""Figures of the ablation runs (:mod:`sar.experiments.ablations`): success against phi (trained at each
phi, and one policy tested at each phi), and bars of SAR-RL against each variant of its representation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sar.experiments import RECIPES
from sar.experiments.ablations import ABLATIONS
from sar.report.collect import Experiment, RunRecord
from sar.report.figures import (
    COLOURS,
    Figure,
    Missing,
    bar_panels,
    bars,
    metric_label,
    pyplot,
    save_figure,
    scores_of,
    seeds_text,
)
from sar.report.stats import bootstrap_mean
from sar.tasks import task_for_env

VARIANT_COLOURS = {"first": "tab:purple", "last": "tab:brown", "random": "tab:gray", "direct": "tab:red"}
VARIANT_LABELS = {
    "first": "first N of a larger fit",
    "last": "last N of a larger fit",
    "random": "random representation",
    "direct": "reference decoding (activations as actions)",
}


def _errorbar(ax, xs: list[float], per_x: list[list[float]], **kwargs) -> int:
    estimates = [bootstrap_mean(v) for v in per_x]
    mean = np.array([e.value for e in estimates])
    err = np.array([[e.value - e.lo, e.hi - e.value] for e in estimates]).T
    n = min(e.n for e in estimates)
    ax.errorbar(xs, mean, yerr=err if n > 1 else None, marker="o", capsize=3, **kwargs)
    return n


def phi_points(experiment: Experiment, env_id: str) -> dict[str, dict[float, list[float]]]:
    """Per measure of :func:`bar_panels` (a success task: any step and final step), the per-seed scores on
    ``env_id`` of SAR-RL trained at each phi (the main run is the recipe's phi), on the seeds all have."""
    runs = [
        r
        for r in experiment.runs
        if r.method == "sar" and (r.role == "target" or r.variant.startswith("phi/")) and env_id in r.evals
    ]
    seeds_at = [{r.config.seed for r in runs if r.config.phi == phi} for phi in {r.config.phi for r in runs}]
    common = set.intersection(*seeds_at) if seeds_at else set()  # every phi on the same seeds, as the claims
    points: dict[str, dict[float, list[float]]] = {}
    for label, measure in bar_panels(task_for_env(env_id).metric):
        by_phi = points.setdefault(label, {})
        for r in sorted((r for r in runs if r.config.seed in common), key=lambda r: r.config.seed):
            by_phi.setdefault(r.config.phi, []).append(measure(r.evals[env_id]))
    return points


def phi_trained(experiment: Experiment, env_id: str, path: Path) -> Figure:
    """Final success of SAR-RL trained at each phi: solid at any step, dashed at the final step."""
    plt = pyplot()
    metric = task_for_env(env_id).metric
    fig, ax = plt.subplots(figsize=(6.4, 4))
    n = 0
    for (label, by_phi), style in zip(phi_points(experiment, env_id).items(), ("-", "--"), strict=False):
        phis = sorted(by_phi)
        name = f"SAR-RL trained at phi, {label}" if metric.is_success else "SAR-RL trained at phi"
        n = _errorbar(ax, phis, [by_phi[p] for p in phis], color=COLOURS["sar"], ls=style, label=name)
    ax.set_xlabel("phi, the weight of SAR in the action (0: plain RL, 1: synergies only)")
    ax.set_ylabel("success rate" if metric.is_success else metric_label(metric, "eval")[1])
    if metric.is_success:
        ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{task_for_env(env_id).name}: training at each phi ({seeds_text(n)})", fontsize=10)
    caption = (
        f"SAR-RL trained on {env_id} at each blend weight phi and evaluated there; mean over seeds, 95% "
        "bootstrap interval with 2+ seeds (paper, appendix: training performance at different values of phi)."
    )
    if metric.is_success:
        caption += " Solid: success at any step of the episode; dashed: at its final step."
    return Figure("ablation-phi", "Blend weight, trained at each phi", save_figure(fig, path), caption)


def phi_posthoc(experiment: Experiment, path: Path) -> Figure:
    """One trained SAR-RL policy per seed, tested with phi changed after training."""
    plt = pyplot()
    runs = [r for r in experiment.runs_of("target") if r.method == "sar" and r.posthoc]
    envs = sorted({env for r in runs for env in r.evals})
    trained = sorted({r.config.phi for r in runs})
    fig, ax = plt.subplots(figsize=(6.4, 4))
    n = 0
    for i, env in enumerate(envs):
        by_phi: dict[float, list[float]] = {}
        for r in runs:
            tested = {r.config.phi: r.evals, **r.posthoc}
            for phi, results in tested.items():
                if env in results:
                    by_phi.setdefault(phi, []).append(results[env].headline())
        phis = sorted(by_phi)
        n = _errorbar(ax, phis, [by_phi[p] for p in phis], color=f"C{i}", label=task_for_env(env).name)
    for phi in trained:
        ax.axvline(phi, color="0.5", ls=":", lw=1)
    ax.set_xlabel(f"phi at test time (trained at {', '.join(f'{p:g}' for p in trained)}: dotted)")
    ax.set_ylabel(metric_label(task_for_env(envs[0]).metric, "eval")[1])
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Post hoc modulation of SAR's weight ({seeds_text(n)})", fontsize=10)
    caption = "The trained SAR-RL policy evaluated with phi changed at test time, nothing retrained."
    return Figure(
        "ablation-phi-posthoc", "Blend weight, changed after training", save_figure(fig, path), caption
    )


def variant_bars(experiment: Experiment, kind: str, path: Path) -> Figure:
    """SAR-RL with the fitted SAR against the ablation's variants, per eval env."""
    main = [r for r in experiment.runs_of("target") if r.method == "sar"]
    variants: dict[str, list[RunRecord]] = {}
    for r in experiment.runs_of("ablation"):
        if r.variant.startswith(f"{kind}/"):
            variants.setdefault(r.variant.split("/", 1)[1], []).append(r)
    envs = sorted({env for rs in variants.values() for r in rs for env in r.evals})
    series = [("SAR-RL (fitted SAR)", COLOURS["sar"], scores_of(main))]
    series += [
        (VARIANT_LABELS.get(name, name), VARIANT_COLOURS.get(name, "0.5"), scores_of(rs))
        for name, rs in sorted(variants.items())
    ]
    title = ABLATIONS[f"reorient-{kind}"].description
    return bars(series, envs, path, title=title, key=f"ablation-{kind}")


def ablation_figures(experiment: Experiment, out: Path) -> tuple[list[Figure], list[Missing]]:
    """Every ablation figure these runs allow; the ablations not run are listed with their command."""
    figures: list[Figure] = []
    missing: list[Missing] = []
    if experiment.recipe is None or experiment.recipe not in RECIPES:
        return figures, missing
    recipe = RECIPES[experiment.recipe]
    ablation_runs = [r for r in experiment.runs_of("ablation") if r.evals]
    for name, ablation in ABLATIONS.items():
        if ablation.base.name != recipe.name:
            continue
        kind = ablation.kind
        if kind == "phi-posthoc":
            present = any(r.posthoc for r in experiment.runs_of("target"))
        else:
            present = any(r.variant.startswith(f"{kind}/") for r in ablation_runs)
        if not present:
            preset = experiment.preset or "<preset>"
            how = f"`sar run {name} --preset {preset} --seeds {','.join(map(str, experiment.seeds)) or '0'}`"
            missing.append(
                Missing(f"ablation-{kind}", f"Ablation: {ablation.description}", f"not run; {how}")
            )
            continue
        path = out / f"ablation-{kind}.png"
        if kind == "phi":
            figures.append(phi_trained(experiment, recipe.train_env, path))
        elif kind == "phi-posthoc":
            figures.append(phi_posthoc(experiment, path))
        else:
            figures.append(variant_bars(experiment, kind, path))
    return figures, missing
