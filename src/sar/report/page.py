"""`sar report`: one static HTML page (opens from disk, no server) with every experiment under a results
folder: its table, figures, statistics, each run's config, the commands behind it, and what is missing."""

from __future__ import annotations

import html
import json
import re
import shutil
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import jinja2

from sar import __version__
from sar.files import find_in_results
from sar.provenance import commit, describe, read_sessions
from sar.report.ablations import ablation_figures
from sar.report.claims import (
    ABLATIONS,
    EARLIER,
    RULE,
    claims_table,
    in_group,
    page_rows,
    split_superseded,
    untested,
)
from sar.report.collect import NOT_RECORDED, Experiment, find_experiments, precision_label
from sar.report.figures import LABELS, Figure, Missing, all_figures, metric_label, seeds_text
from sar.report.learners import INTRO as LEARNERS_NOTE
from sar.report.learners import learner_curves, learner_pairs, learner_rows
from sar.report.summary import table_cells
from sar.tasks import task_for_env

NOT_YET = (
    ("videos", "Rollout videos",
     "no .mp4 / .webm under the experiment folder; make one: `sar video SEED/sar -o SEED/sar/videos/x.mp4`"),
)  # fmt: skip
"""Pieces the paper has that a report may lack; listed as missing unless their files are present."""

TEMPLATE = "template.html"
"""The page (jinja2, autoescaped), beside this module."""


def _command(e: Experiment) -> tuple[str, bool]:
    if e.command:
        return e.command, True
    methods = (
        ",".join(m for m in ("sar", "e2e", "curr") if any(r.method == m for r in e.runs)) or "sar,e2e,curr"
    )
    seeds = ",".join(str(s) for s in e.seeds) or "0"
    out = e.root.parent.parent if e.recipe and e.root.parent.name == e.recipe else e.root.parent
    recipe = e.recipe or "<experiment>"
    return (
        f"sar run {recipe} --preset {e.preset or '<preset>'} --methods {methods} --seeds {seeds} --out {out}",
        False,
    )


def _table(e: Experiment) -> tuple[list[list[str]], str]:
    if not e.rows:
        return [], ""
    envs = list(dict.fromkeys(r["eval_env"] for r in e.rows))
    metric = task_for_env(envs[0]).metric
    column = metric.column
    rank = {m: i for i, m in enumerate(("sar", "curr", "e2e"))}
    table = table_cells(
        e.rows,
        column,
        name=lambda r: LABELS.get(r["method"], r["method"]) + (f" ({r['variant']})" if r["variant"] else ""),
        order=lambda r: (r["variant"], r["trained_on"], rank.get(r["method"], 9), r["seed"]),
    )
    episodes = sorted({r["episodes"] for r in e.rows})
    note = (
        f"{metric_label(metric, 'eval')[1]} per evaluation env, "
        f"{'/'.join(map(str, episodes))} episodes each; "
        "samples and hours are counted from the start of play (SAR-RL's hours include the synergy fit); "
        "recording episodes are the play-policy episodes rolled out to record the activations SAR-RL's "
        "basis was fitted on (the paper does not count them); an episode that made the simulation unstable "
        "counts as a failure with no credit for distance (0 m, or less if it walked backwards)."
    )
    return table, note


def _videos(e: Experiment, out: Path, index: int) -> list[dict[str, str]]:
    found = sorted(find_in_results(e.root, "*.mp4") + find_in_results(e.root, "*.webm"))
    videos = []
    for i, path in enumerate(found):
        target = out / f"e{index}" / "videos" / f"{i:02d}-{path.name}"
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        kind = "video/mp4" if path.suffix == ".mp4" else "video/webm"
        videos.append(
            {"src": str(target.relative_to(out)), "type": kind, "name": str(path.relative_to(e.root))}
        )
    return videos


def _precision_text(precision: Any) -> str:
    """The precision a run trained in, as its config.yaml records it. ``auto`` there is a run made before
    the resolved precision was recorded: the page says so rather than guess which one the machine chose."""
    label = precision_label(precision)
    return f"precision {label}" if label == NOT_RECORDED else label


def _run_summary(run: Any) -> str:
    state = "finished" if run.done else "not finished"
    evals = ", ".join(f"{task_for_env(k).name} {v.headline():.3f}" for k, v in run.evals.items())
    sessions = read_sessions(run.path)  # runs made before sessions were recorded have none: said nothing
    made = f"; {describe(sessions)}" if sessions else ""
    return (
        f"{LABELS.get(run.method, run.method)}, seed {run.seed}, {run.config.steps:,} samples, "
        f"{_precision_text(run.config.agent.precision)}, {state}" + (f"; {evals}" if evals else "") + made
    )


def titles(experiments: list[Experiment], results: Path) -> list[str]:
    """Each experiment's section title: recipe / preset, with its folder (relative to ``results``) where
    another experiment of the page has the same recipe and preset (three "reorient / quick" otherwise)."""
    names = [e.name for e in experiments]

    def folder(e: Experiment) -> str:
        return (
            str(e.root.relative_to(results))
            if e.root.is_relative_to(results) and e.root != results
            else e.root.name
        )

    return [
        f"{n} ({folder(e)})" if names.count(n) > 1 else n for n, e in zip(names, experiments, strict=True)
    ]


def build_report(results: str | Path, out: str | Path, *, command: str = "sar report") -> Path:
    """Write ``out/index.html`` and its figures for every experiment under ``results``; returns the page."""
    results, out = Path(results), Path(out)
    experiments = find_experiments(results)
    out.mkdir(parents=True, exist_ok=True)
    _drop_previous(out, [e.root for e in experiments] + [results])
    sections = []
    for index, (e, title) in enumerate(zip(experiments, titles(experiments, results), strict=True)):
        figures, missing, stats = all_figures(e, out / f"e{index}")
        more, not_run = ablation_figures(e, out / f"e{index}")
        figures, missing = figures + more, missing + not_run
        videos = _videos(e, out, index)
        extra = [Missing(k, t, w) for k, t, w in NOT_YET if not (k == "videos" and videos)]
        table, note = _table(e)
        cmd, recorded = _command(e)
        sections.append({
            "name": title, "anchor": f"e{index}", "root": str(e.root), "seeds": seeds_text(len(e.seeds)),
            "command": cmd, "recorded": recorded, "table": table, "metric_note": note, "stats": stats,
            "figures": [_figure(f, out) for f in figures], "videos": videos, "missing": missing + extra,
            "runs": [
                {"rel": str(r.path.relative_to(e.root)), "summary": _run_summary(r),
                 "config_path": str(r.path / "config.yaml"), "config": (r.path / "config.yaml").read_text()}
                for r in e.runs
            ],
        })  # fmt: skip
    loader = jinja2.PackageLoader("sar.report", ".")
    page = jinja2.Environment(loader=loader, autoescape=True, undefined=jinja2.StrictUndefined).get_template(
        TEMPLATE
    )
    claims, earlier = split_superseded(claims_table(experiments), experiments)
    missing = untested([*claims, *earlier])
    learners, waiting = learner_rows(experiments)
    pairs = learner_pairs(experiments)
    curves = [learner_curves(pair, out / "learners" / f"curves-{i}.png") for i, pair in enumerate(pairs)]
    text = page.render(
        results=str(results), made=datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"), version=__version__,
        commit=commit(mark_changes=False), command=html.unescape(command), experiments=sections,
        claims=page_rows(in_group(claims, "headline")), claims_rule=RULE,
        claims_earlier=page_rows(in_group(earlier, "headline")), claims_earlier_note=EARLIER,
        claims_untested=[c.text for c in missing if c.group == "headline"],
        ablation_claims=page_rows(in_group(claims, "ablation")), ablations_note=ABLATIONS,
        ablations_earlier=page_rows(in_group(earlier, "ablation")),
        ablations_untested=[c.text for c in missing if c.group == "ablation"],
        learner_rows=[r.cells() for r in learners], learners_waiting=waiting, learners_note=LEARNERS_NOTE,
        learner_figures=[_figure(f, out) for f in curves if f is not None],
    )  # fmt: skip
    path = out / "index.html"
    path.write_text(text)
    (out / MANIFEST).write_text(json.dumps({"folders": [f"e{i}" for i in range(len(experiments))]}))
    return path


MANIFEST = ".sar-report.json"
"""The experiment folders a report wrote; the next report into the same folder removes exactly these."""


def _drop_previous(out: Path, keep: list[Path]) -> None:
    """Remove the experiment folders of the report built in ``out`` before (so no figure of an experiment
    that is gone or renumbered stays), never one that holds results or lies outside ``out``."""
    try:
        folders = json.loads((out / MANIFEST).read_text())["folders"]
    except (OSError, ValueError, KeyError, TypeError):
        return  # no report of ours was built here
    for name in folders:
        old = (out / str(name)).resolve()
        if not re.fullmatch(r"e\d+", old.name) or old.parent != out.resolve() or not old.is_dir():
            continue
        if any(k.resolve().is_relative_to(old) for k in keep):
            continue  # a folder that holds results is never removed
        shutil.rmtree(old)


def _figure(f: Figure, out: Path) -> dict[str, str]:
    src = f.path.relative_to(out)
    svg = str(src.with_suffix(".svg")) if f.path.with_suffix(".svg").is_file() else ""
    return {"src": str(src), "svg": svg, "title": f.title, "caption": f.caption}
