"""One table of an experiment's results per run and evaluation env; samples counted from play's start."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sar.evaluate import EvalResult
from sar.experiments.phases import EvalPhase, Phase, TrainPhase
from sar.files import write_table
from sar.runconfig import Method, TrainConfig
from sar.tasks import task_for_env

EXPERIMENT_FILE = "experiment.json"
"""Written by ``sar run`` into the experiment folder: the command line, recipe, preset, methods, seeds."""

COLUMNS = (
    "seed",
    "method",
    "variant",
    "trained_on",
    "samples_total",
    "recording_episodes",
    "wall_clock_h_total",
    "eval_env",
    "episodes",
    "unstable_episodes",
    "distinct_episodes",
    "success_any",
    "success_final",
    "distance_m",
    "return",
    "success_any_stable",
    "success_final_stable",
    "distance_m_stable",
)
"""``success_*`` and ``distance_m`` count an unstable-simulation episode as a failure with no credit for
distance (0 m, or less if it walked backwards); ``*_stable`` leave such episodes out (:mod:`sar.evaluate`).
``recording_episodes``: the play-policy episodes rolled out to record the activations SAR-RL's basis was
fitted on (env interactions the paper does not count in its budgets; 0 for the other methods)."""


def _wall_clock_s(run_dir: Path) -> float | None:
    done = run_dir / "done.json"
    if not done.is_file():
        return None
    return json.loads(done.read_text()).get("wall_clock_s")


def _samples(run_dir: Path, planned: int) -> int:
    """Samples the run actually did (done.json), else what it was planned to do."""
    done = run_dir / "done.json"
    return int(json.loads(done.read_text())["num_timesteps"]) if done.is_file() else planned


def _fit_record(fit_dir: Path) -> dict[str, Any]:
    """``fit.json`` of the basis in ``fit_dir`` ({} without one); a subset basis (``basis.json`` with
    ``of``: :class:`sar.experiments.phases.SubsetPhase`) reads the fit it was taken from."""
    fit, derived = fit_dir / "fit.json", fit_dir / "basis.json"
    if not fit.is_file() and derived.is_file() and "of" in json.loads(derived.read_text()):
        fit = Path(json.loads(derived.read_text())["of"]) / "fit.json"
    return json.loads(fit.read_text()) if fit.is_file() else {}


def _fit_clock_s(fit_dir: Path) -> float:
    """Seconds of recording and fitting behind the basis in ``fit_dir`` (a subset basis: its fit's)."""
    return float(_fit_record(fit_dir).get("wall_clock_s", 0.0))


def recording_episodes(fit_dir: Path | None) -> int:
    """Episodes rolled out to record the activations behind the basis in ``fit_dir`` (0 without one); a
    subset basis counts the fit it was taken from."""
    data = _fit_record(fit_dir) if fit_dir is not None else {}
    if "episodes_requested" in data:
        return int(data["episodes_requested"])
    # fit.json files written before the count was recorded: the episodes kept plus those dropped
    return (
        int(data.get("episodes_kept", 0))
        + int(data.get("unstable_episodes", 0))
        + int(data.get("filtered_episodes", 0))
    )


def _play_dir(config: Any) -> Path | None:
    if config.method is Method.SAR:
        return Path(config.synergies).parent.parent / "play"
    if config.method is Method.CURR:
        return Path(config.init_from)
    return None


def summarize(phases: Sequence[Phase]) -> list[dict[str, Any]]:
    """Rows for every evaluation that exists on disk; samples and wall-clock include the play run's for
    SAR-RL and RL+Curr (paper: budgets are counted from the start of play), and SAR-RL's wall-clock the
    synergy phase's."""
    runs = {p.key: p for p in phases if isinstance(p, TrainPhase)}
    rows = []
    for phase in phases:
        if not isinstance(phase, EvalPhase) or phase.phi is not None:  # post hoc phi: not the run's score
            continue
        for env in phase.env_ids:
            if not phase.output(env).is_file():
                continue
            run = runs[Path(phase.run_dir)]
            config = run.config
            play = _play_dir(config)
            played = (play, runs[play].config.steps) if play is not None and play in runs else None
            fit = Path(config.synergies).parent if config.method is Method.SAR else None
            rows.append(eval_row(config, run.run_dir, EvalResult.load(phase.output(env)), played, fit))
    return rows


def eval_row(
    config: TrainConfig,
    run_dir: Path,
    result: EvalResult,
    play: tuple[Path, int] | None = None,
    fit_dir: Path | None = None,
) -> dict[str, Any]:
    """One table row: ``result`` of the run in ``run_dir``, with the samples and wall-clock of its play run
    (``play``: its directory and planned samples) and of the synergy fit in ``fit_dir`` added."""
    samples, clock = _samples(run_dir, config.steps), _wall_clock_s(run_dir)
    if play is not None:
        samples += _samples(*play)
        play_clock = _wall_clock_s(play[0])
        clock = None if clock is None or play_clock is None else clock + play_clock
    if clock is not None and fit_dir is not None:
        clock += _fit_clock_s(fit_dir)  # recording the play policy and fitting SAR
    return {
        "seed": config.seed,
        "method": config.method.value,
        "variant": variant_of(run_dir),
        "trained_on": config.env_id,
        "samples_total": samples,
        "recording_episodes": recording_episodes(fit_dir),
        "wall_clock_h_total": None if clock is None else round(clock / 3600, 2),
        "eval_env": result.env_id,
        "episodes": len(result.episodes),
        "unstable_episodes": result.unstable_episodes,
        "distinct_episodes": result.distinct_episodes,
        "success_any": round(result.success_any, 4),
        "success_final": round(result.success_final, 4),
        "distance_m": round(result.mean_distance, 3),
        "return": round(result.mean_return, 2),
        "success_any_stable": round(result.success_any_stable, 4),
        "success_final_stable": round(result.success_final_stable, 4),
        "distance_m_stable": round(result.mean_distance_stable, 3),
    }


def variant_of(run_dir: Path) -> str:
    """'phi/phi-0.2' for an ablation run (``.../seed<k>/ablations/phi/phi-0.2``), '' for the experiment's
    own: read below the run's seed folder, so a results folder kept under a folder named ``ablations``
    does not make every run a variant."""
    parts = Path(run_dir).parts
    seeds = [i for i, part in enumerate(parts) if part.startswith("seed") and part[4:].isdigit()]
    below = parts[seeds[-1] + 1 :] if seeds else parts
    return "/".join(below[1:]) if below[:1] == ("ablations",) else ""


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """The table, written whole (a reader such as :mod:`sar.mirror` never sees half of it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_table(path, COLUMNS, rows)


def table_cells(
    rows: Sequence[dict[str, Any]],
    metric: str = "success_any",
    name: Callable[[dict[str, Any]], str] | None = None,
    order: Callable[[dict[str, Any]], Any] | None = None,
) -> list[list[str]]:
    """Header and one row of cells per run (seed, method as ``name`` writes it, trained on, samples,
    hours), evaluation envs (by task name) as columns of ``metric``; runs in ``order`` of their first row
    (default: as they come)."""
    name = name or _name
    envs = list(dict.fromkeys(r["eval_env"] for r in rows))
    by_run: dict[tuple[Any, str, str], dict[str, Any]] = {}
    for r in rows:
        by_run.setdefault((r["seed"], name(r), r["trained_on"]), r)
    firsts = list(by_run.values())
    if order is not None:
        firsts.sort(key=order)
    head = [
        "seed",
        "method",
        "trained on",
        "samples",
        "recording episodes",
        "hours",
        *[task_for_env(e).name for e in envs],
    ]
    lines = [head]
    for first in firsts:
        key = (first["seed"], name(first), first["trained_on"])
        by_env = {r["eval_env"]: r[metric] for r in rows if (r["seed"], name(r), r["trained_on"]) == key}
        hours = first["wall_clock_h_total"]
        lines.append(
            [
                str(first["seed"]),
                key[1],
                task_for_env(first["trained_on"]).name,
                f"{first['samples_total']:,}",
                f"{first.get('recording_episodes') or 0:,}",
                "-" if hours is None else f"{hours:.2f}",
                *[f"{by_env[e]:.3f}" if e in by_env else "-" for e in envs],
            ]
        )
    return lines


def format_table(rows: Sequence[dict[str, Any]], metric: str = "success_any") -> str:
    """Runs as rows, evaluation envs (by task name) as columns of ``metric``, as aligned text."""
    if not rows:
        return "(no evaluations yet)"
    lines = table_cells(rows, metric)
    widths = [max(len(line[i]) for line in lines) for i in range(len(lines[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)) for line in lines)


def _name(row: dict[str, Any]) -> str:
    return f"{row['method']} {row['variant']}" if row.get("variant") else row["method"]


def summary_path(root: Path, experiment: str, recipe: str) -> Path:
    """``summary.csv`` for a recipe's own runs; an ablation's table beside it, not over it."""
    return root / ("summary.csv" if experiment == recipe else f"summary-{experiment}.csv")


def headline_metric(recipe: str) -> str:
    """The column a results table shows: the train env's metric (success at any step, metres walked, or
    return)."""
    from sar.experiments import get_recipe

    metric = task_for_env(get_recipe(recipe).train_env).metric
    return metric.column


def record_experiment(
    root: Path,
    name: str,
    recipe: str,
    preset: str,
    methods: str,
    seeds: list[int],
    command: str,
    at: str | None = None,
) -> None:
    """experiment.json: the command lines behind the folder, for `sar report` (one entry per invocation;
    an ablation's under ``ablations``, the recipe's own under ``command``). ``at``: the invocation's time
    (default now); a sweep whose entries share the folder records its one invocation once."""
    from datetime import UTC, datetime

    from sar.files import write_json_atomically

    path = root / EXPERIMENT_FILE
    old = json.loads(path.read_text()) if path.is_file() else {}
    root.mkdir(parents=True, exist_ok=True)
    invocation = {"command": command, "at": at or datetime.now(UTC).isoformat()}
    record = {"recipe": recipe, "preset": preset, **old}
    if name == recipe:
        record.update(methods=methods, seeds=seeds, command=command)
    else:
        record["ablations"] = {**old.get("ablations", {}), name: command}
    seen = old.get("invocations", [])
    record["invocations"] = seen if invocation in seen else [*seen, invocation]
    write_json_atomically(path, record, indent=1)
