"""Walking distances recorded before the fix of 2026-12-24, found and fixed (``sar fix-distances``).

Until then :func:`sar.evaluate.walked_distance` measured along MyoSuite's target velocity taken as a world
direction (+y for myoLegWalk-v0). MyoSuite's velocity is minus the world-frame one, so its reward asks the
body to move along world -y, the way the model faces: every distance was the negative of the distance
walked forward (measured and pinned in tests/test_distances.py). The records hold everything needed to
fix them exactly. A stable episode's distance is a displacement projected on a direction, so reversing
the direction negates it. An unstable episode keeps what it walked up to a cut-off chosen by step size
alone, so that negates too. Only a mean over episodes that counted an unstable one as min(0, d) cannot be
undone; such a cell of ``evals.csv`` is emptied and counted.

A fixed or new run folder of a walking env carries :data:`MARKER`, so a resumed run never appends new
distances to old ones. Eval JSONs carry ``distance_version`` (:data:`sar.evaluate.DISTANCE_VERSION`).
Files of either kind from before the fix are refused where they are read, with this fix named.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

from sar.errors import SarError
from sar.evaluate import DISTANCE_VERSION, EpisodeRecord, EvalResult
from sar.files import read_table, walk_results, write_json_atomically, write_text_atomically
from sar.tasks import Metric, task_for_env

MARKER = "distance.json"
"""In a run folder of a walking env: its ``evals.csv`` distances are measured as :data:`DISTANCE_VERSION`."""
COLUMNS = ("eval/distance_m", "eval/distance_m_stable")
"""The distance columns of ``evals.csv``."""
SUMMARY_COLUMNS = ("distance_m", "distance_m_stable")
"""The distance columns of an experiment's ``summary*.csv``."""
FIX = "run `sar fix-distances RESULTS` once on the results folder that holds it"


def is_walking(env_id: str) -> bool:
    return task_for_env(env_id).metric is Metric.DISTANCE


def mark(run_dir: Path) -> None:
    """Record in ``run_dir`` that its distances are measured as today."""
    text = {
        "distance_version": DISTANCE_VERSION,
        "measured": "along the world direction the velocity reward asks for (forward is positive)",
    }
    write_json_atomically(Path(run_dir) / MARKER, text, indent=1)


def is_marked(run_dir: Path) -> bool:
    try:
        return json.loads((Path(run_dir) / MARKER).read_text())["distance_version"] >= DISTANCE_VERSION
    except (OSError, ValueError, KeyError, TypeError):
        return False


def check_run(run_dir: Path, env_id: str) -> None:
    """Refuse a walking run whose ``evals.csv`` has rows measured before the fix.

    Raises:
        SarError: naming the folder and the fix.
    """
    if is_walking(env_id) and read_table(Path(run_dir) / "evals.csv") and not is_marked(run_dir):
        raise SarError(
            f"{run_dir}/evals.csv: its walking distances were measured before the fix of 2026-12-24 (they "
            f"count walking forward as negative); {FIX}"
        )


@dataclass
class Fixed:
    """What :func:`fix` changed (or, with ``dry_run``, would change)."""

    evals: list[Path] = field(default_factory=list)
    """Eval JSONs whose episodes' distances were negated."""
    tables: list[Path] = field(default_factory=list)
    """Run folders whose ``evals.csv`` distances were negated (and which were marked)."""
    summaries: list[Path] = field(default_factory=list)
    emptied: int = 0
    """``evals.csv`` means that counted an unstable episode, which cannot be undone: emptied."""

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


def _negated(value: str) -> str:
    return "" if value in ("", None) else repr(-float(value) + 0.0)  # + 0.0: no "-0.0"


def _fixed_table(path: Path) -> tuple[str, int]:
    """``evals.csv`` with its distance columns negated, and how many means had to be emptied."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        header, rows = list(reader.fieldnames or []), list(reader)
    emptied = 0
    for row in rows:
        unstable = float(row.get("eval/unstable_episodes") or 0) > 0
        for column in COLUMNS:
            if column not in row:
                continue
            if column == "eval/distance_m" and unstable and row[column] not in ("", None):
                row[column], emptied = "", emptied + 1  # min(0, d) was averaged in: not invertible
            else:
                row[column] = _negated(row[column])
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=header, lineterminator="\r\n")
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue(), emptied


def _run_env(run_dir: Path) -> str | None:
    from sar.runconfig import TrainConfig

    try:
        return TrainConfig.load(run_dir / "config.yaml").env_id
    except (SarError, OSError):  # a config this version cannot read is not ours to fix
        return None


def fix(results: Path, *, dry_run: bool = False) -> Fixed:
    """Negate every distance under ``results`` measured before the fix, once: eval JSONs (then marked with
    ``distance_version``), walking runs' ``evals.csv`` (then marked with :data:`MARKER`), and the distance
    columns of the experiments' ``summary*.csv``, rewritten from the fixed eval JSONs."""
    results = Path(results)
    if not results.is_dir():
        raise SarError(f"{results}: no such folder; give a results folder (the --out of `sar run`)")
    done = Fixed()
    experiments: set[Path] = set()
    for here, _, files in walk_results(results):
        for name in files:
            path = here / name  # an eval JSON anywhere (`sar eval -o` writes where it is told)
            if name.endswith(".json") and (data := _old_eval(path)) is not None:
                done.evals.append(path)
                if not dry_run:
                    _fixed_eval(data).save(path)
        if "config.yaml" in files and "evals.csv" in files and not is_marked(here):
            env = _run_env(here)
            if env is not None and is_walking(env):
                done.tables.append(here)
                if not dry_run:
                    text, emptied = _fixed_table(here / "evals.csv")
                    write_text_atomically(here / "evals.csv", text)
                    mark(here)
                    done.emptied += emptied
        if any(f.startswith("summary") and f.endswith(".csv") for f in files) and "experiment.json" in files:
            experiments.add(here)
    for root in sorted(experiments):
        done.summaries += _fix_summaries(root, dry_run=dry_run)
    return done


def _fix_summaries(root: Path, *, dry_run: bool) -> list[Path]:
    """The distance columns of ``root``'s ``summary*.csv`` rows, taken from its (fixed) eval JSONs by the
    report's own rows (:func:`sar.report.summary.eval_row`); the files that change."""
    from sar.report.collect import read_experiment

    if dry_run:  # the eval JSONs are not fixed yet: say which summaries hold a walking row
        walking = [
            p
            for p in sorted(root.glob("summary*.csv"))
            if any(is_walking(r["eval_env"]) for r in read_table(p))
        ]
        return walking
    rows = {
        (str(r["seed"]), r["method"], r["variant"], r["trained_on"], r["eval_env"]): r
        for r in read_experiment(root).rows
    }
    changed = []
    for path in sorted(root.glob("summary*.csv")):
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            header, table = list(reader.fieldnames or []), list(reader)
        before = [dict(r) for r in table]
        for row in table:
            key = (row["seed"], row["method"], row.get("variant", ""), row["trained_on"], row["eval_env"])
            if is_walking(row["eval_env"]) and key in rows:
                row.update({c: str(rows[key][c]) for c in SUMMARY_COLUMNS if c in row})
        if table != before:
            text = io.StringIO(newline="")
            writer = csv.DictWriter(text, fieldnames=header, lineterminator="\r\n")
            writer.writeheader()
            writer.writerows(table)
            write_text_atomically(path, text.getvalue())
            changed.append(path)
    return changed
