"""Walking distances recorded before the fix of 2026-12-24, found and fixed (``sar fix-distances``).

Until then :func:`sar.evaluate.walked_distance` measured along MyoSuite's target velocity taken as a world
direction (+y for myoLegWalk-v0). MyoSuite's velocity is minus the world-frame one, so its reward asks the
body to move along world -y, the way the model faces: every distance was the negative of the distance
walked forward (measured and pinned in tests/test_distances.py). The records hold everything needed to
fix them exactly. A stable episode's distance is a displacement projected on a direction, so reversing
the direction negates it. An unstable episode keeps what it walked up to a cut-off chosen by step size
alone, so that negates too. Only a mean over episodes that counted an unstable one as min(0, d) cannot be
undone; such a cell of ``evals.csv`` is emptied and counted.

Every record says how it was measured. Eval JSONs carry ``distance_version``, and each ``evals.csv`` row
carries :data:`VERSION_COLUMN` (:data:`sar.evaluate.DISTANCE_VERSION`). A row that a version from before
the fix appends to a fixed file has no value there, so a mixed file is found and fixed row by row.
Records from before the fix are refused where they are read, with this fix named.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sar.errors import SarError
from sar.evaluate import DISTANCE_VERSION, EpisodeRecord, EvalResult
from sar.files import read_table, walk_results, write_table
from sar.tasks import Metric, task_for_env

VERSION_COLUMN = "eval/distance_version"
"""The ``evals.csv`` column that says how a row's distances were measured (:data:`DISTANCE_VERSION`)."""
COLUMNS = ("eval/distance_m", "eval/distance_m_stable")
"""The distance columns of ``evals.csv``."""
SUMMARY_COLUMNS = ("distance_m", "distance_m_stable")
"""The distance columns of an experiment's ``summary*.csv``."""
LEGACY_MARKER = "distance.json"
"""A run folder fixed by the first version of this fix (one hour of 2026-12-24, on the campaign machine
only): its rows are measured as today, but carry no :data:`VERSION_COLUMN`; :func:`fix` adds it."""
FIX = "run `sar fix-distances RESULTS` once on the results folder that holds it"


def is_walking(env_id: str) -> bool:
    return task_for_env(env_id).metric is Metric.DISTANCE


def row_is_current(row: dict[str, Any]) -> bool:
    try:
        return int(float(row.get(VERSION_COLUMN) or 0)) >= DISTANCE_VERSION
    except ValueError:
        return False


def check_table(path: Path, rows: list[dict[str, str]] | None = None) -> None:
    """Refuse a table of walking evaluations (``evals.csv``; its ``rows`` if already read) with a row
    measured before the fix.

    Raises:
        SarError: naming the file, the row and the fix.
    """
    for i, row in enumerate(read_table(Path(path)) if rows is None else rows, start=2):
        if not row_is_current(row):
            raise SarError(
                f"{path}: its walking distances were measured before the fix of 2026-12-24 (they count "
                f"walking forward as negative; first such row: line {i}); {FIX}"
            )


def check_run(run_dir: Path, env_id: str, rows: list[dict[str, str]] | None = None) -> None:
    """:func:`check_table` on the ``evals.csv`` of a run of ``env_id`` (its ``rows`` if already read), if
    that is a walking env."""
    if is_walking(env_id):
        check_table(Path(run_dir) / "evals.csv", rows)


@dataclass
class Fixed:
    """What :func:`fix` changed (or, with ``dry_run``, would change), and what it could not."""

    evals: list[Path] = field(default_factory=list)
    """Eval JSONs whose episodes' distances were negated."""
    tables: list[Path] = field(default_factory=list)
    """``evals.csv`` files with rows fixed (negated, or for a legacy-marked folder only labelled)."""
    summaries: list[Path] = field(default_factory=list)
    emptied: int = 0
    """``evals.csv`` means that counted an unstable episode, which cannot be undone: emptied."""
    skipped: list[str] = field(default_factory=list)
    """What could not be checked or fixed, and why."""

    @property
    def changed(self) -> bool:
        return bool(self.evals or self.tables or self.summaries)


def _old_eval(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("metric") != Metric.DISTANCE:
        return None
    return data if data.get("distance_version", 1) < DISTANCE_VERSION else None


def _fixed_eval(data: dict) -> EvalResult:
    episodes = tuple(EpisodeRecord(**{**e, "distance": -float(e["distance"])}) for e in data["episodes"])
    return EvalResult(
        data["env_id"], data["metric"], int(data["seed"]), bool(data["deterministic"]), episodes,
        data.get("scored"),
    )  # fmt: skip


def _negated(value: str | None) -> str:
    return "" if value in ("", None) else repr(-float(value) + 0.0)  # + 0.0: no "-0.0"


def _header_and_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def _fix_table(path: Path, legacy: bool) -> int:
    """Rewrite ``evals.csv`` with every row not measured as today fixed; the means emptied. In a folder
    of :data:`LEGACY_MARKER` the rows are measured as today and only gain their label."""
    header, rows = _header_and_rows(path)
    emptied = 0
    for row in rows:
        if row_is_current(row):
            continue
        if not legacy:
            unstable = float(row.get("eval/unstable_episodes") or 0) > 0
            for column in COLUMNS:
                if column not in row:
                    continue
                if column == "eval/distance_m" and unstable and row[column] not in ("", None):
                    row[column], emptied = "", emptied + 1  # min(0, d) was averaged in: not invertible
                else:
                    row[column] = _negated(row[column])
        row[VERSION_COLUMN] = str(DISTANCE_VERSION)
    write_table(path, [*header, *([] if VERSION_COLUMN in header else [VERSION_COLUMN])], rows)
    return emptied


def _run_env(run_dir: Path) -> str:
    from sar.runconfig import TrainConfig

    return TrainConfig.load(run_dir / "config.yaml").env_id


def fix(results: Path, *, dry_run: bool = False) -> Fixed:
    """Negate every distance under ``results`` measured before the fix, once: eval JSONs (then labelled
    ``distance_version``), the rows of walking runs' ``evals.csv`` (then labelled :data:`VERSION_COLUMN`),
    and the distance columns of the experiments' ``summary*.csv``, rewritten from the fixed eval JSONs.
    Each file is replaced whole and atomically, so a fix cut short is finished by running it again."""
    results = Path(results)
    if not results.is_dir():
        raise SarError(f"{results}: no such folder; give a results folder (the --out of `sar run`)")
    done = Fixed()
    experiments: list[Path] = []
    for here, _, files in walk_results(results):
        for name in files:
            path = here / name  # an eval JSON anywhere (`sar eval -o` writes where it is told)
            if not name.endswith(".json") or (data := _old_eval(path)) is None:
                continue
            try:
                result = _fixed_eval(data)
            except (KeyError, TypeError, ValueError) as exc:
                done.skipped.append(f"{path}: not an evaluation this version can read ({exc!r})")
                continue
            done.evals.append(path)
            if not dry_run:
                result.save(path)
        if "config.yaml" in files and "evals.csv" in files:
            _fix_run(here, done, dry_run=dry_run)
        if "experiment.json" in files and any(f.startswith("summary") and f.endswith(".csv") for f in files):
            experiments.append(here)
    for root in experiments:  # after every eval JSON: the summaries are rewritten from the fixed ones
        pending = any(p.is_relative_to(root) for p in [*done.evals, *done.tables])
        _fix_summaries(root, done, dry_run=dry_run, pending=pending)
    return done


def _fix_run(run_dir: Path, done: Fixed, *, dry_run: bool) -> None:
    try:
        env = _run_env(run_dir)
    except (SarError, OSError) as exc:
        done.skipped.append(
            f"{run_dir}/evals.csv: its config.yaml cannot be read, so its env is unknown ({exc})"
        )
        return
    legacy = (run_dir / LEGACY_MARKER).is_file()
    if not is_walking(env):
        return
    if any(not row_is_current(r) for r in read_table(run_dir / "evals.csv")):
        done.tables.append(run_dir / "evals.csv")
        if not dry_run:
            done.emptied += _fix_table(run_dir / "evals.csv", legacy)
    if legacy and not dry_run:
        (run_dir / LEGACY_MARKER).unlink()  # after the rows carry their label: a cut-off fix resumes


def _same(cell: str, value: float) -> bool:
    try:
        number = float(cell)
    except (TypeError, ValueError):
        return False
    return number == float(value) or (math.isnan(number) and math.isnan(float(value)))


def _key(row: dict[str, Any]) -> tuple[str, ...]:
    return (str(row["seed"]), row["method"], row.get("variant") or "", row["trained_on"], row["eval_env"])


def _fix_summaries(root: Path, done: Fixed, *, dry_run: bool, pending: bool) -> None:
    """The distance columns of ``root``'s ``summary*.csv`` rows, as the report's own rows
    (:func:`sar.report.summary.eval_row`) give them from the fixed eval JSONs. With ``dry_run`` and eval
    JSONs or tables still to fix (``pending``), every summary with a walking row is listed."""
    from sar.report.collect import read_experiment

    paths = [
        p for p in sorted(root.glob("summary*.csv")) if any(is_walking(r["eval_env"]) for r in read_table(p))
    ]
    if not paths:
        return
    if dry_run and pending:
        done.summaries += paths
        return
    try:
        rows = {_key(r): r for r in read_experiment(root).rows}
    except SarError as exc:
        done.skipped.append(f"{root}: its summary tables were not checked: {exc}")
        return
    for path in paths:
        header, table = _header_and_rows(path)
        changed = False
        for row in table:
            if not is_walking(row["eval_env"]):
                continue
            if (ours := rows.get(_key(row))) is None:
                done.skipped.append(
                    f"{path}: a row ({', '.join(_key(row))}) has no evaluation to check against"
                )
                continue
            for column in SUMMARY_COLUMNS:
                if column in row and not _same(row[column], ours[column]):
                    row[column], changed = str(ours[column]), True
        if changed:
            done.summaries.append(path)
            if not dry_run:
                write_table(path, header, table)
