"""Time to a result per learner: evaluated success (Reorient8) or metres walked (myoLegWalk-v0) against
samples and against wall-clock, several seeds per learner, one pinned core per run.

    python benchmarks/time_to_result.py --out runs/ttr --task reorient8 --algos sac,crossq,simba \\
        --seeds 0,1,2 --samples 300000 [--hours 1.5] [--jobs 2] \\
        [--reference docs/performance/time-to-result/reference]

Candidates (``--algos``, comma-separated): ``reference`` (the MyoSuite SAR tutorial's SAC settings: 1 env,
1 update per sample, fp32), or a learner of :mod:`sar.learners` with the ``quick`` presets' run settings
(``sar.experiments.recipe.QUICK_AGENT``: 4 envs, 0.25 updates per sample, precision auto) and the learner's
own defaults; ``NAME:U`` sets U updates per sample (``crossq:1``), ``NAME:U:W`` also scales every hidden
width by W (``simba:0.5:0.5``). ``sac`` is the SAC quick default every other is compared with.

Every run is an ordinary ``sar train`` run (``--threads 1``, pinned to core ``slot % cores``) with
evaluations during training on the same episode set (``--eval-every`` samples, 100 episodes on the hand,
20 on the legs; ``time/train_s`` excludes them). Runs start seed by seed (every candidate
at seed 0 first), and running the same command again resumes unfinished runs
from their checkpoints. A run ends at ``--samples`` or after ``--hours`` of training wall-clock.

What the JSON (last line printed; also ``OUT/time_to_result.json``) holds, from the runs that finished their
budget (``not_finished`` lists the others: ``--report-only`` beside a measurement still running), per
candidate:
- ``curve``: on the evaluation steps every seed of the candidate has (runs stop after ``--hours``, so seeds
  end at different sample counts; the curve ends with the shortest), the mean over seeds, a percentile
  bootstrap band over seeds (with 3 seeds this is about the range of the seeds, not a 95% interval), ``n``
  seeds, and ``train_s``, the mean over seeds of the training wall-clock at that step; and on a wall-clock
  grid (each seed's last evaluation at or before the time);
- ``final_level``: the mean of the curve's last 3 points (= the mean over seeds of each seed's last 3
  evaluations among those steps);
- ``to_sac_level``: samples and wall-clock until the seed-mean curve holds SAC's final level for two
  evaluations in a row (the time of the first of the two; the untrained step 0 never counts), and each
  seed's own; ``fraction_of_sac_time``: that wall-clock over SAC's time to its own level, which is the same
  measure on SAC's curve, or, where SAC's curve never holds its level twice in a row (noise around its
  plateau), the curve's last point (the mean over seeds of the training time at the last step all its
  seeds have); SAC's own fraction is 1 either way, and
  ``sac_level.reached_by_sac`` says which;
- ``at_equal_wall_clock``: the level (mean and band) at the earliest of all runs' last-evaluation times
  (where the shortest run ends: every run has been evaluated up to then);
- ``worse_per_sample_than_sac``: evaluation steps from 50k samples on (50k included) where its band lies
  wholly below SAC's at the same step (SAC's nearest evaluation within half its median interval);
- ``pick``: the rule of docs/performance.md applied: among candidates with ``worse_per_sample_than_sac``
  empty, the smallest fraction of SAC's time (``measure``: ``fraction_of_sac_cost`` with ``--costs``,
  else ``fraction_of_sac_time``), and whether it meets the target (at most 1/3); no pick when any
  candidate has fewer than 3 seeds, or when the runs (and the ``--costs`` measurements) record more than
  one kind of CPU (or some record one and some none);
- ``machines``: each run's kind of CPU (model, features, family: :func:`sar.provenance.cpu_kind`) from its
  ``sessions.jsonl`` (:mod:`sar.provenance`), "not recorded"
  for runs made before runs recorded it (wall-clock ratios hold only between runs of one machine);
- ``analysed_with``: when this analysis was written, its command, commit and machine
  (:func:`sar.provenance.measured_with`); the runs' own stacks are in their ``sessions.jsonl``;
- with ``--reference`` (a reference run directory, e.g. the committed one) or the ``reference``
  candidate: the reference level (mean of its last 3 evaluations), its wall-clock to that level (two in a
  row, else its whole training), and each candidate's time to that level as a fraction of it. A reference
  from another run or machine is labelled so (``machine``, and ``side_by_side`` false with a ``note`` when
  it and the candidates do not record one kind of CPU): ratios are only sound side by side
  (docs/performance.md).
- with ``--costs FILE [FILE ...]`` (``benchmarks/learner_cost.py`` JSON files of these candidates, and of
  ``reference`` with ``--reference``; one of fresh agents and one of trained ones with its ``--trained``):
  times without the host's drift. Runs made one after another on a shared host drift with it by more than
  the learners differ (docs/performance.md, 2026-12-24); a run's samples do not, and costs measured side
  by side in one process drift alike. So each time to a level also comes as samples x the candidate's
  cost per sample (the mean over the files): ``cost_s`` beside ``train_s``, ``fraction_of_sac_cost``,
  ``fraction_of_reference_cost``, ``at_equal_cost`` (where the curve that costs least in all ends), and
  ``costs`` (the files, each one's cost per sample, the machines); the pick then uses
  ``fraction_of_sac_cost``. Files of other configs (their ``config``), of another env, or missing a
  candidate are refused before anything trains.
Plot: ``OUT/time_to_result.png`` (and .svg), both axes (with ``--costs``, a third: samples x cost).

With ``--mirror DIR`` (outside ``OUT``), each finished run's small files (:mod:`sar.mirror`'s list:
config.yaml, metrics.csv, evals.csv, done.json, sessions.jsonl, never checkpoints), a reference run that
lies under ``OUT`` (one elsewhere is not copied), and the analysis (JSON and plot, remade from the runs
finished so far) are copied to the same places under ``DIR`` at the start and whenever a run finishes: a
measurement of several hours that spans sessions and machines can be committed run by run, and
``--report-only --out DIR`` remakes the analysis from the copy alone. A copy that fails (a full disk) is
said once and stops no run.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

TASKS = {
    "reorient8": {"env": "myoHandReorient8-v0", "column": "eval/success_any", "label": "success",
                  "episodes": 100},
    "walk": {"env": "myoLegWalk-v0", "column": "eval/distance_m", "label": "metres walked",
             "episodes": 20},
}  # fmt: skip
LEVEL_LAST = 3
"""A run's level: the mean of its last 3 evaluations (one 100-episode evaluation of one policy swings
+-0.1 on Reorient8)."""
AFTER = 50_000
"""Per-sample comparison from this many samples on (the issue's 'after 50k samples'; 50k included)."""
MIN_SEEDS = 3
"""No pick with fewer seeds per candidate (docs/performance.md)."""
TARGET = 1 / 3
"""The issue's target: SAC's final level in at most a third of SAC's wall-clock."""


def agent_for(name: str) -> Any:
    """The AgentConfig a candidate name stands for (module docstring; ``sar.experiments.recipe``)."""
    from sar.experiments.recipe import candidate_agent

    return candidate_agent(name)


def run_config(name: str, task: dict[str, Any], seed: int, samples: int, eval_every: int) -> Any:
    from sar.runconfig import TrainConfig

    return TrainConfig(
        env_id=task["env"],
        steps=samples,
        seed=seed,
        agent=agent_for(name),
        checkpoint_every=25_000,
        eval_every=eval_every,
        eval_episodes=task["episodes"],
    )


def other_configs(configs: dict[tuple[str, int], Any], runs: dict[tuple[str, int], Path]) -> list[str]:
    """The runs whose config.yaml is not what their candidate's name gives now (a learner's defaults changed
    since they trained, e.g. simba's critics on 2026-12-23): they measure another learner."""
    from sar.runconfig import TrainConfig

    return [
        f"{name} seed {seed}"
        for (name, seed), config in configs.items()
        if (runs[name, seed] / "config.yaml").is_file()
        and not TrainConfig.load(runs[name, seed] / "config.yaml").same_learning(config)
    ]


def trained_s(run: Path) -> float:
    """Training wall-clock so far (evaluations excluded): the last metrics row, else 0."""
    from sar.files import last_row

    row = last_row(run / "metrics.csv")
    return float(row.get("time/train_s") or 0.0) if row else 0.0


def start(config_path: Path, run: Path, core: int) -> subprocess.Popen:
    if (run / "config.yaml").is_file():
        args = ["--config", str(run / "config.yaml"), "--resume"]
    else:
        args = ["--config", str(config_path), "--out", str(run)]
    run.parent.mkdir(parents=True, exist_ok=True)
    log = open(run.parent / f"{run.name}.log", "a")  # the child holds it
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cores = sorted(os.sched_getaffinity(0))
    return subprocess.Popen(
        [sys.executable, "-m", "sar.cli", "train", *args, "--threads", "1"],
        stdout=log, stderr=log, env=env,
        preexec_fn=lambda: os.sched_setaffinity(0, [cores[core % len(cores)]]),
    )  # fmt: skip


# ------------------------------------------------------------- analysis (pure: evals rows in, numbers out)
def level(evals: list[dict[str, str]], column: str, last: int = LEVEL_LAST) -> float:
    values = [float(r[column]) for r in evals[-last:]]
    return sum(values) / len(values)


def first_holding(ys: list[float], target: float, steps: list[float]) -> int | None:
    """Index of the first of two evaluations in a row at or above ``target`` (to float rounding: a level
    is a mean of the very values it is compared with); the untrained policy's evaluation at step 0 reaches
    nothing."""
    for i, (a, b) in enumerate(pairwise(ys)):
        if steps[i] > 0 and min(a, b) >= target - 1e-9:
            return i
    return None


def checked(rows: list[dict[str, str]], column: str, where: str) -> list[dict[str, str]]:
    """``rows`` of an evals.csv, refused (SarError naming the file and row) where a step, a wall-clock or
    the measure is missing or not a finite number: one NaN would silently drop a step from a band."""
    from sar.errors import SarError

    for i, row in enumerate(rows, start=2):
        for key in ("step", "time/train_s", column):
            try:
                ok = np.isfinite(float(row.get(key) or "nan"))
            except ValueError:
                ok = False
            if not ok:
                raise SarError(
                    f"{where} line {i}: no finite {key} ({row.get(key)!r}); rerun or remove that run"
                )
    return rows


def on_time_grid(evals: list[dict[str, str]], column: str, grid: np.ndarray) -> np.ndarray:
    """The last evaluated value at or before each time of ``grid`` (NaN before the first)."""
    t = np.array([float(r["time/train_s"]) for r in evals])
    y = np.array([float(r[column]) for r in evals])
    idx = np.searchsorted(t, grid, side="right") - 1
    return np.where(idx >= 0, y[np.clip(idx, 0, None)], np.nan)


def summarise(runs: dict[str, dict[int, list[dict[str, str]]]], column: str) -> dict[str, Any]:
    """Curves, levels and times per candidate (module docstring); ``runs[name][seed]`` = evals rows."""
    from sar.report.stats import bootstrap_mean, curve_band

    horizon = min(float(ev[-1]["time/train_s"]) for seeds in runs.values() for ev in seeds.values())
    grid = np.linspace(0, horizon, 61)
    out: dict[str, Any] = {}
    for name, seeds in runs.items():
        curves = [([float(r["step"]) for r in ev], [float(r[column]) for r in ev]) for ev in seeds.values()]
        steps, mean, lo, hi = curve_band(curves)  # on the steps every seed has
        at_step_time = [
            float(np.mean([next(float(r["time/train_s"]) for r in ev if float(r["step"]) == s)
                           for ev in seeds.values()]))
            for s in steps
        ]  # fmt: skip
        timed = np.array([on_time_grid(ev, column, grid) for ev in seeds.values()])
        at_time = [bootstrap_mean(col[~np.isnan(col)]) if (~np.isnan(col)).any() else None for col in timed.T]
        common = {float(s) for s in steps[-LEVEL_LAST:]}
        final = bootstrap_mean(
            [level([r for r in ev if float(r["step"]) in common], column) for ev in seeds.values()]
        )
        out[name] = {
            "seeds": sorted(seeds),
            "curve": {
                "samples": steps.tolist(),
                "mean": mean.tolist(),
                "lo": lo.tolist(),
                "hi": hi.tolist(),
                "n": len(seeds),
                "train_s": at_step_time,
            },
            "curve_wall_clock": {
                "train_s": grid.tolist(),
                "mean": [e.value if e else None for e in at_time],
                "lo": [e.lo if e else None for e in at_time],
                "hi": [e.hi if e else None for e in at_time],
            },
            "final_level": {"mean": final.value, "lo": final.lo, "hi": final.hi, "n": final.n},
            "samples_total": {str(s): int(ev[-1]["step"]) for s, ev in seeds.items()},
            "train_s_total": {str(s): float(ev[-1]["time/train_s"]) for s, ev in seeds.items()},
            "at_equal_wall_clock": {"train_s": horizon, **_estimate(at_time[-1])},
        }
    return out


def _estimate(e: Any) -> dict[str, Any]:
    return {"mean": e.value, "lo": e.lo, "hi": e.hi} if e else {"mean": None, "lo": None, "hi": None}


def time_to(
    summary: dict[str, Any], seeds: dict[int, list[dict[str, str]]], column: str, target: float
) -> dict[str, Any]:
    """Samples and wall-clock until the seed-mean curve holds ``target`` (two in a row), and per seed."""
    c = summary["curve"]
    i = first_holding(c["mean"], target, c["samples"])
    per_seed = {}
    for s, ev in seeds.items():
        j = first_holding([float(r[column]) for r in ev], target, [float(r["step"]) for r in ev])
        per_seed[str(s)] = None if j is None else {"samples": int(ev[j]["step"]),
                                                   "train_s": float(ev[j]["time/train_s"])}  # fmt: skip
    mean = None if i is None else {"samples": int(c["samples"][i]), "train_s": c["train_s"][i]}
    return {"target": target, "mean_curve": mean, "per_seed": per_seed}


def worse_per_sample(mine: dict[str, Any], sac: dict[str, Any], after: int = AFTER) -> list[int]:
    """Evaluation steps >= ``after`` where ``mine``'s band lies wholly below SAC's at SAC's nearest step
    within half of SAC's median evaluation interval (a learner with more samples per rollout evaluates at,
    say, 25,008 rather than 25,000). Refused when no step from ``after`` on has such a partner: an empty list
    must mean "never worse", not "never compared"."""
    from sar.errors import SarError

    a, b = mine["curve"], sac["curve"]
    theirs = np.array(b["samples"], dtype=float)
    tol = float(np.median(np.diff(theirs))) / 2 if theirs.size > 1 else 0.0  # one close pair changes nothing
    worse, compared = [], 0
    for s, hi in zip(a["samples"], a["hi"], strict=True):
        if s < after:
            continue
        j = int(np.argmin(np.abs(theirs - s)))
        if abs(theirs[j] - s) <= tol:
            compared += 1
            if hi < b["lo"][j]:
                worse.append(int(s))
    if not compared:
        raise SarError(
            f"no evaluation from {after:,} samples on lines up with SAC's (steps {a['samples']} against "
            f"{b['samples']}): train both longer or evaluate them at the same steps"
        )
    return worse


Found = dict[str, dict[str, list[dict[str, Any]]]]
"""Per candidate and seed (a string, as in the JSON), the :func:`sar.provenance.machine` records of a run's
sessions; [] for a run made before runs recorded them."""

NOT_RECORDED = "not recorded"


def machine_records(runs: dict[tuple[str, int], Path]) -> Found:
    """Each run's machine records, from its ``sessions.jsonl`` (:mod:`sar.provenance`)."""
    from sar.provenance import read_sessions

    found: Found = {}
    for (name, seed), run in sorted(runs.items()):
        found.setdefault(name, {})[str(seed)] = [s.get("machine", {}) for s in read_sessions(run)]
    return found


def kind_label(records: list[dict[str, Any]]) -> str:
    """A run's kind(s) of CPU (:func:`sar.provenance.cpu_kind`: model, features, family) joined by " / ",
    or "not recorded"."""
    from sar.provenance import cpu_kind

    return " / ".join(sorted({cpu_kind(r) for r in records})) or NOT_RECORDED


def machines(found: Found) -> dict[str, dict[str, str]]:
    """The JSON's ``machines``: :func:`kind_label` per candidate and seed."""
    return {name: {seed: kind_label(r) for seed, r in seeds.items()} for name, seeds in found.items()}


def mixed_machines(found: Found) -> list[str]:
    """The distinct kinds of CPU recorded by the runs of ``found``, if more than one (the wall-clock ratios
    would then compare machines, not learners), with "not recorded" among them when some runs record
    theirs and some do not (then nothing says the unrecorded ones ran on the same machine); [] when all
    record one kind, or none records any (runs made before the record: the benchmark's docs name their
    machine). A run recorded before runs recorded the CPU's family counts as the kind of its model and
    features (:func:`sar.provenance.distinct_kinds`)."""
    from sar.provenance import distinct_kinds

    runs = [records for seeds in found.values() for records in seeds.values()]
    cpus = distinct_kinds(r for records in runs for r in records)
    if cpus and not all(runs):
        cpus.append(NOT_RECORDED)
    return sorted(cpus) if len(cpus) > 1 else []


def pick(
    candidates: dict[str, Any],
    min_seeds: int = MIN_SEEDS,
    target: float = TARGET,
    found: Found | None = None,
    measure: str = "fraction_of_sac_time",
) -> dict[str, Any]:
    """The pre-written rule (docs/performance.md): the smallest fraction of SAC's time (``measure``:
    ``fraction_of_sac_time``, wall-clock as measured, or ``fraction_of_sac_cost``, samples x cost per
    sample side by side) among candidates with ``worse_per_sample_than_sac`` empty; none with fewer than
    ``min_seeds`` seeds per candidate, and none when the runs (and the costs' measurement, as ``--costs``
    in ``found``) record different machines (:func:`mixed_machines`)."""
    if found and (cpus := mixed_machines(found)):
        what = "runs and --costs measurements" if "--costs" in found else "runs"
        return {
            "candidate": None,
            "why": f"{what} made on different machines ({' | '.join(cpus)}); no verdict",
        }
    few = {
        n: len(s["seeds"]) for n, s in candidates.items() if n != "reference" and len(s["seeds"]) < min_seeds
    }
    if few:
        return {"candidate": None, "why": f"fewer than {min_seeds} seeds: {few}; no verdict yet"}
    eligible = {
        n: s[measure] for n, s in candidates.items()
        if n != "reference" and not s["worse_per_sample_than_sac"] and s[measure] is not None
    }  # fmt: skip
    if not eligible:
        return {"candidate": None, "why": "no candidate reaches SAC's level without being worse per sample"}
    best = min(eligible, key=lambda n: eligible[n])
    return {
        "candidate": best, measure: eligible[best], "meets_target": eligible[best] <= target,
        "target": target, "eligible": eligible, "measure": measure,
    }  # fmt: skip


def compare(
    runs: dict[str, dict[int, list[dict[str, str]]]],
    column: str,
    reference: list[dict[str, str]] | None = None,
    reference_source: str | None = None,
    found: Found | None = None,
    costs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Everything the JSON reports but the configs: :func:`summarise`, then the times to SAC's level and to
    the reference's, and the per-sample comparison with SAC; with ``costs`` (:func:`load_costs`) also each
    time as samples x cost per sample (:func:`with_costs`), which the pick then uses."""
    summary = summarise(runs, column)
    result: dict[str, Any] = {"candidates": summary}
    if "sac" in summary:
        sac_level = summary["sac"]["final_level"]["mean"]
        sac_time = time_to(summary["sac"], runs["sac"], column, sac_level)["mean_curve"]
        sac_s = sac_time["train_s"] if sac_time else summary["sac"]["curve"]["train_s"][-1]
        result["sac_level"] = {
            "level": sac_level, "train_s": sac_s, "reached_by_sac": sac_time is not None,
            "how": "mean of SAC's curve's last 3 points; its time: the first of two in a row at the level, "
                   "else the curve's last point",
        }  # fmt: skip
        for name, s in summary.items():
            s["to_sac_level"] = time_to(s, runs[name], column, sac_level)
            reached = s["to_sac_level"]["mean_curve"]
            s["fraction_of_sac_time"] = reached["train_s"] / sac_s if reached else None
            s["worse_per_sample_than_sac"] = worse_per_sample(s, summary["sac"])
        summary["sac"]["fraction_of_sac_time"] = 1.0  # by definition, also where it never held its level
    if reference is None and "reference" in runs:
        reference, reference_source = runs["reference"][min(runs["reference"])], "this benchmark's run"
    if reference:
        ref_level = level(reference, column)
        values = [float(r[column]) for r in reference]
        j = first_holding(values, ref_level, [float(r["step"]) for r in reference])
        ref_s = float(reference[j]["time/train_s"]) if j is not None else float(reference[-1]["time/train_s"])
        result["reference_level"] = {
            "level": ref_level, "train_s": ref_s, "source": reference_source,
            "how": "mean of its last 3 evaluations; its time: first two in a row at the level, else its "
                   "whole training",
        }  # fmt: skip
        result["reference_level"]["samples"] = int(reference[j if j is not None else -1]["step"])
        for name, s in summary.items():
            s["to_reference_level"] = time_to(s, runs[name], column, ref_level)
            reached = s["to_reference_level"]["mean_curve"]
            s["fraction_of_reference_time"] = reached["train_s"] / ref_s if reached else None
    if costs:
        with_costs(result, costs)
        if found is not None:
            found = {**found, "--costs": {str(i): [m] if m else [] for i, m in enumerate(costs["machines"])}}
    if "sac" in summary:
        measure = "fraction_of_sac_cost" if costs else "fraction_of_sac_time"
        result["pick"] = pick(summary, found=found, measure=measure)
    return result


# --------------------------------------------- time without the host's drift: samples x side-by-side cost
COST_HOW = (
    "samples to the level x the learner's seconds per sample measured side by side "
    "(benchmarks/learner_cost.py: the candidates visited in turn in one process, so a host that slows "
    "slows all alike), in place of wall-clock measured one run after another"
)


def load_costs(
    paths: list[Path], names: list[str], env: str, optional: tuple[str, ...] = ()
) -> dict[str, Any]:
    """:func:`compare`'s ``costs`` from one or more ``benchmarks/learner_cost.py`` JSON files: per candidate
    the mean over the files of its seconds per sample (:func:`read_costs`), each file's, and the machines
    they were measured on. Several files: a sample's cost changes along a run (its weights, its buffer,
    its episodes), so docs/performance.md averages a fresh agent's and a trained one's. A name of
    ``optional`` (the ``--reference`` run's ``reference``, which a file of trained agents may lack) is
    averaged over the files that have it, and left out where none has."""
    read = [read_costs(path, names, env, optional) for path in paths]
    have = [n for n in [*names, *optional] if any(n in r["per_sample_s"] for r in read)]
    files = {n: [r["per_sample_s"][n] for r in read if n in r["per_sample_s"]] for n in have}
    return {
        "sources": [str(p) for p in paths], "measured_at": [r["measured_at"] for r in read],
        "machines": [r["machine"] for r in read],
        "per_sample_s": {n: float(np.mean(v)) for n, v in files.items()}, "per_file_s": files,
        "how": COST_HOW,
    }  # fmt: skip


def read_costs(path: Path, names: list[str], env: str, optional: tuple[str, ...] = ()) -> dict[str, Any]:
    """One ``benchmarks/learner_cost.py`` JSON: each candidate's seconds per sample (collection + updates
    per sample x one update), the machine it was measured on and when. Refused (SarError naming the fix)
    when it is of another env, lacks a candidate of ``names`` (those of ``optional`` may be absent), or
    measured another config of one (or predates its ``config`` record)."""
    from sar.errors import SarError

    algos = ",".join([*names, *optional])
    fix = (
        f"measure them: python benchmarks/learner_cost.py --algos {algos} --env {env} --out {path} "
        "(with --trained RUNS for trained agents)"
    )
    if not path.is_file():
        raise SarError(f"--costs {path}: no such file; {fix}")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SarError(f"--costs {path}: cannot read it as JSON ({exc}); {fix}") from None
    if not isinstance(data, dict) or not isinstance(data.get("candidates"), dict):
        raise SarError(f"--costs {path}: not a benchmarks/learner_cost.py result; {fix}")
    if data.get("env") != env:
        raise SarError(f"--costs {path}: measured on {data.get('env')}, the runs on {env}; {fix}")
    per_sample: dict[str, float] = {}
    for name in [*names, *optional]:
        cost = data["candidates"].get(name)
        if cost is None and name in optional:
            continue
        if cost is None:
            raise SarError(f"--costs {path}: no cost of {name}; {fix}")
        if not isinstance(cost, dict) or cost.get("config") != json.loads(
            json.dumps(agent_for(name).to_dict())
        ):
            raise SarError(
                f"--costs {path}: {name} was measured with another config than it gives now (or before "
                f"learner_cost.py recorded its config); {fix}"
            )
        try:
            update_ms = float(cost["updates_per_sample"]) * float(cost["update_ms"])
            per_sample[name] = (float(cost["collect_ms_per_sample"]) + update_ms) / 1e3
        except (KeyError, TypeError, ValueError):
            raise SarError(f"--costs {path}: {name} lacks its update or collection time; {fix}") from None
    provenance = data.get("provenance") or {}
    return {"measured_at": provenance.get("at"), "machine": provenance.get("machine") or {},
            "per_sample_s": per_sample}  # fmt: skip


def with_costs(result: dict[str, Any], costs: dict[str, Any]) -> None:
    """Add to :func:`compare`'s ``result`` each time to a level as samples x cost per sample (``cost_s``),
    the fractions of SAC's and of the reference's so measured (``fraction_of_sac_cost``,
    ``fraction_of_reference_cost``) and the levels at equal cost (``at_equal_cost``: where the candidate
    whose curve costs least in all ends). Runs one after another on a shared host drift with it by more
    than learners differ (docs/performance.md, 2026-12-24); samples do not, and costs side by side drift
    alike."""
    per = costs["per_sample_s"]
    summary = result["candidates"]
    result["costs"] = {**costs, "machines": [kind_label([m] if m else []) for m in costs["machines"]]}
    for name, s in summary.items():
        for key in ("to_sac_level", "to_reference_level"):
            if reached := (s.get(key) or {}).get("mean_curve"):
                reached["cost_s"] = reached["samples"] * per[name]
    if "sac_level" in result:
        sac = summary["sac"]
        samples = (sac["to_sac_level"]["mean_curve"] or {}).get("samples") or sac["curve"]["samples"][-1]
        result["sac_level"]["cost_s"] = samples * per["sac"]
        for s in summary.values():
            reached = s["to_sac_level"]["mean_curve"]
            s["fraction_of_sac_cost"] = reached["cost_s"] / result["sac_level"]["cost_s"] if reached else None
        sac["fraction_of_sac_cost"] = 1.0  # by definition, as its fraction of time
    if (ref := result.get("reference_level")) and "reference" not in per:
        ref["cost_note"] = "no --costs file has the reference's: no fraction of its cost"
    elif ref:
        ref["cost_s"] = ref["samples"] * per["reference"]
        for s in summary.values():
            reached = s["to_reference_level"]["mean_curve"]
            s["fraction_of_reference_cost"] = reached["cost_s"] / ref["cost_s"] if reached else None
    horizon = min(s["curve"]["samples"][-1] * per[name] for name, s in summary.items())
    for name, s in summary.items():
        c = s["curve"]
        within = [k for k, n in enumerate(c["samples"]) if n * per[name] <= horizon * (1 + 1e-9)]
        at = {key: c[key][within[-1]] if within else None for key in ("samples", "mean", "lo", "hi")}
        s["at_equal_cost"] = {"cost_s": horizon, **at}  # None: its first evaluation costs more


def band_text(result: dict[str, Any]) -> str:
    """What the plot's bands are, by the most seeds any candidate (the reference aside) has: a percentile
    bootstrap over 2 or 3 seeds spans about their range, over one seed nothing."""
    counts = [len(s["seeds"]) for name, s in result["candidates"].items() if name != "reference"]
    seeds = max(counts, default=1)
    if seeds == 1:
        return "one seed each, so no band"
    if seeds <= 3:
        return f"bootstrap band over seeds ({seeds} seeds: about their range)"
    return "bootstrap band over seeds"


def plot(result: dict[str, Any], task: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = (result.get("costs") or {}).get("per_sample_s")
    fig, axes = plt.subplots(1, 3 if per else 2, figsize=(18 if per else 12, 4.6))
    for k, (name, s) in enumerate(result["candidates"].items()):
        colour = "0.35" if name == "reference" else f"C{k}"
        n = len(s["seeds"])
        label = f"{name} ({n} seed{'' if n == 1 else 's'})"
        c = s["curve"]
        axes[0].plot(np.array(c["samples"]) / 1e3, c["mean"], marker=".", color=colour, label=label)
        axes[0].fill_between(np.array(c["samples"]) / 1e3, c["lo"], c["hi"], color=colour, alpha=0.2)
        w = s["curve_wall_clock"]
        t = np.array(w["train_s"]) / 60
        mean = np.array([np.nan if v is None else v for v in w["mean"]], dtype=float)
        lo = np.array([np.nan if v is None else v for v in w["lo"]], dtype=float)
        hi = np.array([np.nan if v is None else v for v in w["hi"]], dtype=float)
        axes[1].plot(t, mean, color=colour, label=label)
        axes[1].fill_between(t, lo, hi, color=colour, alpha=0.2)
        if per:
            cost = np.array(c["samples"]) * per[name] / 60
            axes[2].plot(cost, c["mean"], marker=".", color=colour, label=label)
            axes[2].fill_between(cost, c["lo"], c["hi"], color=colour, alpha=0.2)
    xlabels = [
        "samples (thousands)",
        "training wall-clock (minutes, one pinned core each)",
        *(["samples x cost per sample measured side by side (minutes)"] if per else []),
    ]
    for ax, xlabel in zip(axes, xlabels, strict=True):
        if "sac_level" in result:
            ax.axhline(
                result["sac_level"]["level"], color="C0", ls=":", lw=1, label="SAC quick default's level"
            )
        if "reference_level" in result:
            ax.axhline(
                result["reference_level"]["level"], color="0.35", ls="--", lw=1, label="reference's level"
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"{task['label']}, {task['episodes']} evaluation episodes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(f"Time to a result on {task['env']}: mean over seeds, {band_text(result)}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".svg"))


def analyse(
    runs: dict[tuple[str, int], Path],
    column: str,
    reference: Path | None,
    costs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """:func:`compare` on the runs' evals.csv files as they are on disk (checked first), with ``costs``
    (:func:`load_costs`) if given."""
    from sar.distances import check_table
    from sar.errors import SarError
    from sar.files import read_table

    def table(run: Path) -> list[dict[str, str]]:
        rows = read_table(run / "evals.csv")
        if column == "eval/distance_m":  # refused if measured before the walking direction's fix
            check_table(run / "evals.csv", rows)
        return checked(rows, column, str(run / "evals.csv"))

    evals: dict[str, dict[int, list[dict[str, str]]]] = {}
    for (name, seed), run in runs.items():
        if rows := table(run):
            evals.setdefault(name, {})[seed] = rows
    if not evals:
        raise SarError("no run has evaluations yet; run the same command again")
    ref = table(reference) if reference else None
    found = machine_records(runs)
    result = compare(evals, column, ref, str(reference) if reference else None, found, costs)
    if "reference_level" in result:  # from --reference, else from the reference candidate's own run
        own = machine_records({("reference", 0): reference})["reference"] if reference else found["reference"]
        result["reference_level"].update(reference_machine(own[min(own)], found))
    return {"machines": machines(found), **result}


def reference_machine(ref: list[dict[str, Any]], found: Found) -> dict[str, Any]:
    """The reference run's kind(s) of CPU (its machine records ``ref``, :func:`kind_label`) and whether every
    run of ``found`` records the same one (``side_by_side``): the second target, a fraction of the
    reference's wall-clock, is a ratio of two machines' times otherwise, or of unknown ones when some
    record none."""
    runs = [records for seeds in found.values() for records in seeds.values()]
    side = not mixed_machines({**found, "--reference": {"0": ref}}) and all([ref, *runs])
    out: dict[str, Any] = {"machine": kind_label(ref), "side_by_side": side}
    if not side:
        out["note"] = (
            "the reference's run and the candidates' do not all record one kind of CPU: each candidate's "
            "fraction_of_reference_time compares two machines' wall-clock (or unknown ones), not a "
            "side-by-side ratio"
        )
    return out


def mirror(out: Path, dest: Path, finished: list[Path], reference: Path | None) -> None:
    """Copy the finished runs' small files (:func:`sar.mirror.copy_small_files`), a reference run under
    ``out`` and the analysis files to the same places under ``dest``."""
    import shutil

    from sar.mirror import copy_small_files

    src = out.resolve()
    for run in [r.resolve() for r in [*finished, *([reference] if reference else [])]]:
        if run.is_dir() and src in run.parents:
            copy_small_files(run, dest / run.relative_to(src), changed_only=True)
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("time_to_result.json", "time_to_result.png", "time_to_result.svg"):
        if (src / name).is_file():
            shutil.copyfile(src / name, dest / name)


def main() -> None:
    from sar.errors import SarError

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--task", choices=sorted(TASKS), default="reorient8")
    parser.add_argument("--algos", default="sac,crossq,simba", help="candidates, comma-separated")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--samples", type=int, default=300_000, help="samples per run at most")
    parser.add_argument("--hours", type=float, default=None, help="training wall-clock per run at most")
    parser.add_argument("--eval-every", type=int, default=25_000)
    parser.add_argument("--eval-episodes", type=int, help="episodes per evaluation (hand 100, legs 20)")
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)), help="runs at once")
    parser.add_argument("--reference", type=Path, help="a reference run directory (its evals.csv)")
    parser.add_argument("--report-only", action="store_true", help="train nothing; summarise what exists")
    parser.add_argument(
        "--costs",
        type=Path,
        nargs="+",
        help="benchmarks/learner_cost.py JSONs: times as samples x the mean of their costs per sample",
    )
    parser.add_argument(
        "--mirror", type=Path, help="copy finished runs' small files and the analysis here as runs finish"
    )
    args = parser.parse_args()
    args.out = args.out.expanduser()  # a quoted "~/..." means the home folder here too
    args.mirror = args.mirror.expanduser() if args.mirror else None
    args.reference = args.reference.expanduser() if args.reference else None
    args.costs = [c.expanduser() for c in args.costs] if args.costs else None
    if args.mirror:
        from sar.mirror import Mirror

        try:  # sar sweep's --mirror check: neither folder inside the other, not a file
            Mirror.parse([str(args.mirror.resolve())], args.out)
        except SarError as exc:
            parser.error(str(exc))
    task = TASKS[args.task]
    if args.eval_episodes:
        task = {**task, "episodes": args.eval_episodes}
    try:
        names = [n.strip() for n in args.algos.split(",") if n.strip()]
        seeds = [int(s) for s in args.seeds.split(",")]
        # seed-major: a measurement stopped part-way has every candidate at the same number of seeds
        configs = {
            (n, s): run_config(n, task, s, args.samples, args.eval_every) for s in seeds for n in names
        }
    except (SarError, ValueError) as exc:
        parser.error(str(exc))
    try:  # a wrong --costs is said now, not after hours of training
        optional = ("reference",) if args.reference and "reference" not in names else ()
        costs = load_costs(args.costs, names, task["env"], optional) if args.costs else None
    except SarError as exc:
        parser.error(str(exc))
    budget = args.hours * 3600 if args.hours else float("inf")
    runs = {key: args.out / key[0].replace(":", "_") / f"seed{key[1]}" for key in configs}
    other = other_configs(configs, runs)
    if other and not args.report_only:
        parser.error(
            f"{', '.join(other)} in {args.out} trained with another config than the candidate gives now "
            "(its config.yaml); measure into a new --out, or delete those runs"
        )
    for (name, seed), cfg in configs.items():
        path = args.out / "configs" / f"{name.replace(':', '_')}-seed{seed}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        cfg.save(path)

    def finished(key: tuple[str, int]) -> bool:
        return (runs[key] / "done.json").is_file() or trained_s(runs[key]) >= budget

    def finished_runs() -> dict[tuple[str, int], Path]:
        return {k: r for k, r in runs.items() if finished(k)}

    def report() -> dict[str, Any]:
        """The analysis of the runs that finished their budget (a seed just started would cut every curve
        to its first steps), written to ``--out`` (and copied to ``--mirror``)."""
        from sar.provenance import measured_with

        done = finished_runs()
        result = {
            "task": args.task, "env": task["env"], "metric": task["column"],
            "eval_episodes": task["episodes"], "configs": {n: agent_for(n).to_dict() for n in names},
            "runs_of_other_configs": other,
            "not_finished": sorted(f"{n} seed {s}" for n, s in runs.keys() - done.keys()),
            **analyse(done, task["column"], args.reference, costs),
            "analysed_with": measured_with(Path(__file__).parent),  # the runs': their sessions.jsonl
        }  # fmt: skip
        (args.out / "time_to_result.json").write_text(json.dumps(result, indent=1))
        plot(result, task, args.out / "time_to_result.png")
        if args.mirror:
            mirror(args.out, args.mirror, list(done.values()), args.reference)
        return result

    warned: set[str] = set()

    def keep() -> None:
        """As runs finish, with ``--mirror``: their files and the analysis so far, in the copy. A failure
        (no evaluations yet, a full disk, a lost mount) is said once and stops no measurement."""
        if not args.mirror or args.report_only:
            return
        try:
            try:
                report()
            except SarError:  # no run has evaluations yet: the finished runs' files are still copied
                mirror(args.out, args.mirror, list(finished_runs().values()), args.reference)
        except Exception as exc:  # the runs go on; the next call copies what was missed
            if type(exc).__name__ not in warned:
                warned.add(type(exc).__name__)
                print(
                    f"time_to_result: --mirror {args.mirror}: {exc}; the runs stay in {args.out}",
                    file=sys.stderr,
                )

    queue = [] if args.report_only else [k for k in configs if not finished(k)]
    procs: dict[tuple[str, int], tuple[subprocess.Popen, int]] = {}
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    failed = []
    print(f"time_to_result: {len(queue)} runs to train, {args.jobs} at once", file=sys.stderr)
    keep()
    while queue or procs:
        busy = {slot for _, slot in procs.values()}
        for slot in range(args.jobs):
            if queue and slot not in busy and not stop["now"]:
                key = queue.pop(0)
                path = args.out / "configs" / f"{key[0].replace(':', '_')}-seed{key[1]}.yaml"
                procs[key] = (start(path, runs[key], slot), slot)
                busy.add(slot)
                print(f"  start {key[0]} seed {key[1]} on core slot {slot}", file=sys.stderr)
        time.sleep(5)
        ended = False
        for key, (proc, _) in list(procs.items()):
            if proc.poll() is not None:
                if proc.returncode != 0:
                    failed.append(key)
                del procs[key]
                ended = True
            elif stop["now"] or trained_s(runs[key]) >= budget:
                proc.send_signal(signal.SIGTERM)  # evaluates nothing more, checkpoints, exits
                proc.wait()
                del procs[key]
                ended = True
        if ended and not stop["now"]:
            keep()  # before the next run starts on the freed core
        if stop["now"] and not procs:
            sys.exit("stopped; run the same command again to resume")
    if failed:
        sys.exit(f"{', '.join(f'{n} seed {s}' for n, s in failed)} failed; see the .log beside each run")
    try:
        result = report()
    except SarError as exc:
        print(f"time_to_result: {exc}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
