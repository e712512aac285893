"""Copies of a results folder's small files in a second place, so that finished work outlives the disk
it ran on (a cluster's scratch space, a machine that is replaced, a session that is cut off).

What is kept is what a result is read from and a later phase needs, never weights: each run's config.yaml,
metrics.csv, evals.csv, contributions.csv, done.json, sessions.jsonl and eval/*.json, a synergy phase's
fit.json, synergies.npz and activations.npz (the ablations derive their bases from it), a derived basis's
basis.json, and an experiment's summary.csv (or summary-<ablation>.csv) and experiment.json. A folder
seeded from such a copy keeps every finished phase done (:func:`sar.rundir.exported`), and a sweep given
the copy seeds a new results folder from it itself (:meth:`Mirror.restore`). No library does
this selective, resumable copy (rsync would need the filter spelled out and is not on every node), so it
is written here.
"""

from __future__ import annotations

import fnmatch
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from sar.errors import SarError
from sar.files import walk_results
from sar.lifeline import alive

KEEP = (
    "config.yaml", "metrics.csv", "evals.csv", "contributions.csv", "done.json", "fit.json", "synergies.npz",
    "activations.npz", "basis.json", "summary*.csv", "experiment.json", "eval/*.json", "sessions.jsonl",
)  # fmt: skip


def small_files(src: Path, *, finished: bool = False) -> Iterator[Path]:
    """The files under ``src`` that :data:`KEEP` names (relative to their run folder), as paths relative to
    ``src``; safe beside a sweep that writes ``src`` (checkpoints, which it rotates, are never entered).
    With ``finished``, a training run that has not finished (config.yaml, no done.json: still training, or
    stopped) is left out with everything under it."""
    for here, dirs, files in walk_results(src):
        if finished and "config.yaml" in files and "done.json" not in files:
            dirs[:] = []
            continue
        dirs[:] = [d for d in dirs if d != "final"]  # the final model: weights only
        below_eval = (
            "eval" in here.relative_to(src).parts
        )  # RUN/eval/<env>.json, RUN/eval/phi-0.33/<env>.json
        for name in files:
            rel = f"eval/{name}" if below_eval else name
            if any(fnmatch.fnmatch(rel, pattern) for pattern in KEEP):
                yield (here / name).relative_to(src)


def copy_small_files(
    src: Path, dest: Path, *, finished: bool = False, changed_only: bool = False
) -> list[Path]:
    """Copy :func:`small_files` of ``src`` to the same places under ``dest``; returns the copies made.
    Each lands whole (a temporary name, then a rename), so a copy stopped midway leaves no torn file. With
    ``changed_only``, a file whose copy has its size and modification time is not copied again."""
    copied = []
    for rel in small_files(src, finished=finished):
        source, target = src / rel, dest / rel
        try:
            stat = source.stat()
        except FileNotFoundError:  # replaced or removed since it was listed
            continue
        if changed_only and _same(stat, target):
            continue
        _copy_whole(source, target, stat)
        copied.append(target)
    return copied


def _copy_whole(source: Path, target: Path, stat: os.stat_result | None = None) -> None:
    """Copy ``source`` to ``target`` under a temporary name, then rename it: no torn file if stopped."""
    stat = stat or source.stat()
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.name}.{os.getpid()}.part")
    shutil.copyfile(source, partial)
    os.utime(partial, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # the listed file's time, not a newer one's
    os.replace(partial, target)


FINISHED_MARKS = ("done.json", "fit.json", "basis.json")
"""Files only a finished phase leaves: a training run's, a synergy fit's, a derived basis'."""


RESTORING = ".sar-restoring"
"""In a results folder being seeded from its copy (:meth:`Mirror.restore`) until the last file lands."""

SWEEP_STATE = "sweeps"
"""``OUT/sweeps/<name>/``: a sweep's own state (its lock, spec, status), not results."""


def _is_new(root: Path) -> bool:
    """Absent, empty, or holding only a sweep's state (:data:`SWEEP_STATE`, from a start that trained
    nothing) or a restore cut short (:data:`RESTORING`). Anything else, a link included, is results."""
    if not os.path.lexists(root):
        return True
    if root.is_symlink() or not root.is_dir():
        return False
    if (root / RESTORING).exists():
        return True
    with os.scandir(root) as entries:
        return all(e.name == SWEEP_STATE and e.is_dir(follow_symlinks=False) for e in entries)


def _finished_phases(root: Path) -> bool:
    """Whether ``root`` holds any finished phase (:data:`FINISHED_MARKS`)."""
    if not root.is_dir():
        return False
    return any(set(files).intersection(FINISHED_MARKS) for _, _, files in walk_results(root))


def _same(stat: os.stat_result, target: Path) -> bool:
    try:
        there = target.stat()
    except FileNotFoundError:
        return False
    return there.st_size == stat.st_size and there.st_mtime_ns == stat.st_mtime_ns  # copy2 keeps it


@dataclass
class Mirror:
    """Where a sweep keeps copies of its finished phases' small files: pairs of (a folder under the
    results root, the folder its copy goes to). :meth:`update` copies what is new or changed; a failure
    (a full disk, a lost mount) is said once and does not stop the sweep, whose results stay in place."""

    pairs: Sequence[tuple[Path, Path]]
    failed: set[Path] = field(default_factory=set)
    swept: set[Path] = field(default_factory=set)

    @classmethod
    def parse(cls, values: Sequence[str], out: Path) -> Mirror:
        """``--mirror DIR`` (all of ``out``) or ``--mirror SUBFOLDER=DIR`` (``out``/SUBFOLDER only),
        repeatable. Refused: a copy inside what it copies, or what it copies inside its copy."""
        pairs = []
        for value in values:
            sub, sep, where = value.partition("=")
            if not sep or value.startswith(("/", "~", ".")):  # a path, even one with '=' in it
                sub, where = "", value
            elif not where:
                raise SarError(f"--mirror {value!r}: give a folder after '=' (SUBFOLDER=DIR)")
            elif Path(sub).is_absolute() or ".." in Path(sub).parts:
                raise SarError(
                    f"--mirror {value!r}: SUBFOLDER is a folder under the results, such as reorient/quick"
                )
            src = (out / sub if sub else out).expanduser().resolve()
            dest = Path(where).expanduser().resolve()
            if dest == src or src in dest.parents or dest in src.parents:
                raise SarError(
                    f"--mirror {value!r}: {dest} and {src} contain one another; give a folder outside the "
                    "results"
                )
            if dest.exists() and not dest.is_dir():
                raise SarError(f"--mirror {value!r}: {dest} is a file; give a folder")
            pairs.append((src, dest))
        return cls(pairs)

    def restorable(self) -> list[tuple[Path, Path, list[Path]]]:
        """The pairs whose results folder is new (:func:`_is_new`: a new machine, a new results disk) while
        their copy holds a finished phase: (results folder, copy, the copy's small files it lacks, the
        files that mark a phase finished last). A folder with anything in it is the truth on its disk and
        is left alone, so a phase deleted there to be trained again (play's done.json, a synergy folder)
        stays deleted."""
        found = []
        for src, dest in self.pairs:
            if not _is_new(src) or not _finished_phases(dest):
                continue
            files = [rel for rel in small_files(dest, finished=True) if not os.path.lexists(src / rel)]
            files.sort(key=lambda rel: rel.name in FINISHED_MARKS)  # stable: a run's marks after its tables
            if files or (src / RESTORING).exists():
                found.append((src, dest, files))
        return found

    def restore(self) -> list[tuple[Path, Path, int]]:
        """Put back into each new results folder its copy's small files (:meth:`restorable`), as seeding it
        by hand from the copy would, so that the sweep skips what finished on another disk instead of
        training it again; returns (results folder, copy, files copied). The folder carries
        :data:`RESTORING` until the last file has landed, so a restore cut short is finished by the next."""
        restored = []
        for src, dest, files in self.restorable():
            src.mkdir(parents=True, exist_ok=True)
            (src / RESTORING).touch()
            copied = 0
            for rel in files:
                try:
                    _copy_whole(dest / rel, src / rel)
                except FileNotFoundError:  # gone from the copy since it was listed
                    continue
                copied += 1
            (src / RESTORING).unlink()
            restored.append((src, dest, copied))
        return restored

    def not_put_back(self) -> list[tuple[Path, Path, list[Path]]]:
        """For results folders that are not new: the finished phases of the copy that are not finished
        there (their folders, relative to it), which a sweep trains again; (results folder, copy,
        phases). Deleted there on purpose, or lost: the sweep says so, and a copy by hand keeps them."""
        found = []
        for src, dest in self.pairs:
            if _is_new(src) or not dest.is_dir():
                continue
            lacking = sorted(
                rel.parent for rel in small_files(dest, finished=True)
                if rel.name in FINISHED_MARKS and not (src / rel).exists()
            )  # fmt: skip
            if lacking:
                found.append((src, dest, lacking))
        return found

    def update(self, warn: Callable[[str], None]) -> int:
        """Copy the finished phases' new or changed small files; returns how many were copied."""
        copied = 0
        for src, dest in self.pairs:
            if not src.is_dir():
                continue
            try:
                if dest not in self.swept and dest.is_dir():  # a copy cut short by a kill, once per sweep
                    for partial in dest.rglob(".*.part"):
                        pid = partial.name.rsplit(".", 2)[-2]
                        if not (pid.isdigit() and alive(int(pid))):  # not another live sweep's
                            partial.unlink(missing_ok=True)
                    self.swept.add(dest)
                copied += len(copy_small_files(src, dest, finished=True, changed_only=True))
            except OSError as exc:
                if dest not in self.failed:
                    warn(f"mirror: could not copy {src} to {dest} ({exc}); the results stay in {src}")
                self.failed.add(dest)
            else:
                self.failed.discard(dest)
        return copied
