"""Small-file I/O shared by the whole package: atomic JSON writes and the CSV tables runs append to.

One writer and one reader, so that every file a run or a sweep leaves behind is either complete or absent
(a kill between the write and the rename leaves the old file), and every table is read the same way.
"""

from __future__ import annotations

import csv
import fnmatch
import io
import json
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO


def write_text_atomically(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) via a temporary file and a rename: a kill leaves the old file or none."""
    return write_bytes_atomically(path, text.encode())


def write_bytes_atomically(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and a rename (an exported policy file, any text)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path


def write_table(path: Path, fieldnames: Sequence[str], rows: Iterable[dict[str, Any]]) -> Path:
    """A CSV table written whole (a reader such as :mod:`sar.mirror` never sees half of it)."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(fieldnames))
    writer.writeheader()
    writer.writerows(rows)
    return write_text_atomically(path, text.getvalue())


def write_json_atomically(path: Path, data: Any, indent: int | None = None) -> Path:
    """:func:`write_text_atomically` of ``data`` as JSON."""
    return write_text_atomically(path, json.dumps(data, indent=indent))


def read_json(path: Path) -> Any:
    """The JSON in ``path`` (which must exist)."""
    return json.loads(Path(path).read_text())


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The records of a JSON-lines log, oldest first; [] when there is none. A line cut short by a process
    killed while writing it is skipped."""
    if not Path(path).is_file():
        return []
    records = []
    for line in Path(path).read_text().splitlines():
        try:
            records.append(json.loads(line))
        except ValueError:
            continue
    return records


def read_table(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV table (metrics.csv, evals.csv, ...) as dicts; ``[]`` when the file does not exist.

    A last line cut short (a writer killed mid-row) is left out: it has fewer cells than the header.
    """
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        return [dict(zip(header, row, strict=True)) for row in reader if len(row) == len(header)]


def last_row(path: Path) -> dict[str, str]:
    """The last complete row of a table (``{}`` when there is none)."""
    rows = read_table(path)
    return rows[-1] if rows else {}


def open_table(path: Path, columns: tuple[str, ...]) -> tuple[TextIO, csv.DictWriter]:
    """Open a table for appending rows (the caller closes the handle); a file from an older version keeps
    its own header, and values for columns it lacks are left out of its rows."""
    path = Path(path)
    new = not path.is_file() or path.stat().st_size == 0
    header = list(columns)
    if not new:
        with path.open(newline="") as f:
            header = next(csv.reader(f))
    handle = open(path, "a", newline="")
    writer = csv.DictWriter(handle, fieldnames=header, extrasaction="ignore")
    if new:
        writer.writeheader()
    return handle, writer


def drop_rows_after(path: Path, step: int) -> None:
    """Rows whose ``step`` (first column) is past ``step``: a resume repeats those samples."""
    path = Path(path)
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    kept = lines[:1]
    for line in lines[1:]:
        try:
            if line.strip() and float(line.split(",")[0]) <= step:
                kept.append(line)
        except ValueError:  # a row cut short by a kill
            continue
    if len(kept) != len(lines):
        write_text_atomically(path, "".join(kept))


def file_sha256(path: str | Path) -> str:
    """A file's SHA-256, read in 1 MiB blocks."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _is_checkpoint(name: str) -> bool:
    return name == "checkpoint" or name.startswith("checkpoint.")  # .1, .2, .tmp, .damaged


def walk_results(root: Path) -> Iterator[tuple[Path, list[str], list[str]]]:
    """``os.walk`` over a results folder that a run or a sweep may be writing: checkpoint directories (which
    :mod:`sar.checkpoints` rotates by renaming) are not entered, and a directory that vanishes between being
    listed and being entered is skipped, where ``Path.rglob`` raises FileNotFoundError (Python < 3.13).
    Names come sorted; pruning ``dirs`` in place prunes the walk, as with ``os.walk``."""
    for here, dirs, files in os.walk(root):  # onerror=None: a vanished directory is skipped
        dirs[:] = sorted(d for d in dirs if not _is_checkpoint(d))
        yield Path(here), dirs, sorted(files)


def find_in_results(root: Path, pattern: str) -> list[Path]:
    """The files under ``root`` whose names match ``pattern`` (fnmatch), outside checkpoints, sorted; safe
    on a folder a live run writes (:func:`walk_results`)."""
    found = [here / f for here, _, files in walk_results(root) for f in files if fnmatch.fnmatch(f, pattern)]
    return sorted(found)
