"""Find the experiments under a results folder and read what their runs wrote, by layout alone.

An experiment folder is one that holds ``seed<k>/`` folders (``sar run`` writes ``OUT/<recipe>/<preset>/``;
a copied folder such as docs/results/reorient-quick/ works the same). Inside a seed folder, ``play/``,
``synergies/``, one run per method and ``transfer/<env>/<method>/``. Paths inside config.yaml files are not
followed, so results stay readable after they are moved.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sar.distances import check_run
from sar.errors import SarError
from sar.evaluate import EvalResult
from sar.experiments import RECIPES
from sar.files import find_in_results, read_table, walk_results
from sar.report.summary import EXPERIMENT_FILE, eval_row, variant_of
from sar.runconfig import Method, TrainConfig
from sar.rundir import CONTRIBUTIONS

if TYPE_CHECKING:
    from sar.agents import AgentConfig

SEED_DIR = re.compile(r"^seed(\d+)$")


@dataclass(frozen=True)
class RunRecord:
    """One training run and what it wrote."""

    path: Path
    config: TrainConfig
    role: str
    """'play', 'target' (the recipe's train env), 'transfer' or 'ablation'."""
    play_steps: int
    """Samples of the play run before it (SAR-RL, RL+Curr), else 0: curves are offset by it."""
    curve: list[dict[str, str]]
    """Rows of evals.csv (evaluations during training)."""
    evals: dict[str, EvalResult]
    """Final evaluations by env id (eval/<env>.json)."""
    done: bool
    posthoc: dict[float, dict[str, EvalResult]] = field(default_factory=dict)
    """SAR-RL evaluated with another phi (eval/phi-<x>/<env>.json), by phi."""
    contributions: list[dict[str, str]] = field(default_factory=list)
    """SAR-RL: each synergy's share of mean |a_N| per evaluation during training (contributions.csv)."""
    metrics: list[dict[str, str]] = field(default_factory=list)
    """Rows of metrics.csv (training episodes)."""

    @property
    def variant(self) -> str:
        """'phi/phi-0.2' for an ablation run, '' otherwise."""
        return variant_of(self.path)

    @property
    def method(self) -> str:
        return self.config.method.value

    @property
    def seed(self) -> int:
        return self.config.seed


@dataclass
class Experiment:
    """The runs of one experiment folder."""

    root: Path
    recipe: str | None
    """Recipe name (experiment.json, else matched by the runs' envs), or None for runs of no recipe."""
    preset: str | None
    runs: list[RunRecord] = field(default_factory=list)
    fits: dict[int, dict[str, Any]] = field(default_factory=dict)
    """synergies/fit.json by seed (VAF curve, frames, N)."""
    command: str | None = None
    """The `sar run` command line, when experiment.json recorded it."""
    superseded_by: str | None = None
    """experiment.json's ``superseded_by``: a later experiment folder beside this one (relative to its
    parent) whose claims rows replace this one's once it has them
    (:func:`sar.report.claims.split_superseded`)."""
    rows: list[dict[str, Any]] = field(default_factory=list)
    """The experiment table: one row per run and evaluation env (:func:`sar.report.summary.eval_row`)."""

    @property
    def name(self) -> str:
        return " / ".join(p for p in (self.recipe or self.root.name, self.preset) if p)

    @property
    def seeds(self) -> list[int]:
        return sorted({r.seed for r in self.runs})

    def runs_of(self, role: str) -> list[RunRecord]:
        return [r for r in self.runs if r.role == role]


NOT_RECORDED = "not recorded"


def precision_label(precision: object) -> str:
    """A run's precision as its config.yaml records it; ``auto`` there is a run made before the resolved
    precision was recorded (:data:`NOT_RECORDED`), which readers say rather than guess."""
    return NOT_RECORDED if str(precision) == "auto" else str(precision)


def find_experiments(results: str | Path) -> list[Experiment]:
    """Every experiment folder at or under ``results``, sorted by path."""
    results = Path(results)
    if not results.is_dir():
        raise ValueError(f"{results}: no such folder; give the --out of `sar run` (e.g. runs)")
    roots = []
    for here, dirs, _ in walk_results(results):
        if any(SEED_DIR.match(d) for d in dirs):
            roots.append(here)
        dirs[:] = [d for d in dirs if not SEED_DIR.match(d)]  # a seed holds no experiments of its own
    roots.sort()
    if SEED_DIR.match(results.name):
        roots = [results.parent]
    return [read_experiment(root) for root in roots]


def read_experiment(root: Path) -> Experiment:
    meta = json.loads((root / EXPERIMENT_FILE).read_text()) if (root / EXPERIMENT_FILE).is_file() else {}
    experiment = Experiment(
        root, meta.get("recipe"), meta.get("preset"), command=meta.get("command"),
        superseded_by=meta.get("superseded_by"),
    )  # fmt: skip
    for seed_dir in sorted(d for d in root.iterdir() if d.is_dir() and SEED_DIR.match(d.name)):
        play_cfg = seed_dir / "play" / "config.yaml"
        play_steps = TrainConfig.load(play_cfg).steps if play_cfg.is_file() else 0
        seed = int(SEED_DIR.match(seed_dir.name).group(1))
        fit = seed_dir / "synergies" / "fit.json"
        if fit.is_file():
            experiment.fits[seed] = json.loads(fit.read_text())
        for cfg in find_in_results(seed_dir, "config.yaml"):
            run = _read_run(cfg.parent, seed_dir, play_steps)
            if run.seed != seed:
                raise SarError(
                    f"{run.path}: config.yaml says seed {run.seed} but the run is under {seed_dir.name}/ "
                    "(copied into another seed's folder?); move it back, or rerun it there"
                )
            experiment.runs.append(run)
            experiment.rows += _rows(run, seed_dir)
    if experiment.recipe is None:
        experiment.recipe = _match_recipe(experiment.runs)
    if experiment.preset is None and experiment.recipe is not None:
        experiment.preset = _match_preset(experiment.recipe, experiment.runs)
    return experiment


def _read_run(path: Path, seed_dir: Path, play_steps: int) -> RunRecord:
    config = TrainConfig.load(path / "config.yaml")
    parts = path.relative_to(seed_dir).parts
    roles = {"transfer": "transfer", "ablations": "ablation"}
    role = "play" if config.method is Method.PLAY else roles.get(parts[0], "target")
    before = play_steps if config.method in (Method.SAR, Method.CURR) else 0
    evals = {p.stem: EvalResult.load(p) for p in sorted((path / "eval").glob("*.json"))}
    posthoc = {
        float(d.name.removeprefix("phi-")): {p.stem: EvalResult.load(p) for p in sorted(d.glob("*.json"))}
        for d in sorted((path / "eval").glob("phi-*"))
        if d.is_dir()
    }
    done = (path / "done.json").is_file()
    curve, shares = read_table(path / "evals.csv"), read_table(path / CONTRIBUTIONS)
    check_run(path, config.env_id, curve)  # a curve of distances measured before the fix is refused
    metrics = read_table(path / "metrics.csv")
    return RunRecord(path, config, role, before, curve, evals, done, posthoc, shares, metrics)


def _rows(run: RunRecord, seed_dir: Path) -> list[dict[str, Any]]:
    if run.role == "play":
        return []
    play = (seed_dir / "play", run.play_steps) if run.play_steps else None
    fit = seed_dir / "synergies" if run.config.method is Method.SAR else None
    return [eval_row(run.config, run.path, result, play, fit) for result in run.evals.values()]


def _match_recipe(runs: list[RunRecord]) -> str | None:
    targets = {r.config.env_id for r in runs if r.role == "target"}
    for name, recipe in RECIPES.items():
        if recipe.train_env in targets:
            return name
    return None


def _match_preset(recipe: str, runs: list[RunRecord]) -> str | None:
    """The preset whose train budget equals the SAR-RL / RL+Curr runs' samples and whose learner (its widths,
    envs and updates per sample) is theirs: ``quick`` and ``fast`` share their budgets and differ in the
    learner; None when no preset matches."""
    targets = [r for r in runs if r.role == "target" and r.method in ("sar", "curr")]
    steps = {r.config.steps for r in targets}
    learners = {learner_of(r.config.agent) for r in targets}
    for name, budget in RECIPES[recipe].presets.items():
        if steps == {budget.train} and learners == {learner_of(budget.agent)}:
            return name
    return None


def learner_of(agent: AgentConfig) -> tuple[str, tuple[int, ...], tuple[int, ...], int, float]:
    """What tells two presets of equal budgets apart: the learner, its widths and its run settings
    (``paper-samples`` and ``paper`` share their train samples and differ in envs and updates per sample)."""
    return (
        str(agent.algo), tuple(agent.net_arch), tuple(agent.critic_arch), agent.n_envs,
        float(agent.updates_per_step),
    )  # fmt: skip
