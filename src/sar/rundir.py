"""A run directory on disk: checkpoints, the run's own basis, its tables, its lock, its clock.

Layout (written by :func:`sar.train.train`): ``config.yaml``; ``checkpoint/`` and ``checkpoint.1/`` (the
newest two: model with its optimisers and step counter, normaliser, replay buffer, RNG states, state.json,
and the manifest last; :mod:`sar.checkpoints`); ``synergies.npz`` (SAR-RL:
the copy of the basis the run trains and is scored on); ``metrics.csv``, ``evals.csv``,
``contributions.csv``; ``tb/``; and, when finished, ``final/`` and ``done.json``.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sar.checkpoints import (  # noqa: F401  (the run directory's checkpoint API, from one place)
    BUFFER,
    NEWEST,
    checkpoint_step,
    recover_checkpoint,
    restore_rng_state,
    rng_state,
    save_checkpoint,
    select_checkpoint,
    write_manifest,
)
from sar.errors import RunBusy
from sar.files import drop_rows_after, file_sha256, read_table

if TYPE_CHECKING:
    from sar.agents import Agent
    from sar.runconfig import TrainConfig

METRICS_COLUMNS = ("step", "episodes", "train/return", "train/success_any", "train/sps", "time/train_s")
EVAL_COLUMNS = (
    "step",
    "time/train_s",
    "eval/success_any",
    "eval/success_final",
    "eval/return",
    "eval/distance_m",
    "eval/episodes",
    "eval/unstable_episodes",
    "eval/distance_version",
)
"""``eval/distance_version``: how the row's distances were measured (:data:`sar.distances.VERSION_COLUMN`)."""
CONTRIBUTIONS = "contributions.csv"
"""SAR-RL runs with evaluations during training: per evaluation, each synergy's share of mean |a_N|."""
TABLES = ("metrics.csv", "evals.csv", CONTRIBUTIONS)
KEPT_BASIS = "synergies.npz"
"""The basis a SAR-RL run trains and is scored on: its copy of ``config.synergies`` made at its start."""


# ---------------------------------------------------------------------------------------------- the lock
@contextmanager
def exclusive(run_dir: Path) -> Iterator[None]:
    """Refuse a second process on one run directory (an advisory lock; the OS drops it when one dies)."""
    with open(Path(run_dir) / ".lock", "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunBusy(f"{run_dir} is being trained by another process; wait or stop it") from None
        yield


# ------------------------------------------------------------------------------------------ TensorBoard
def has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def tensorboard_writer(run_dir: Path, purge_step: int | None = None) -> Any:
    """A SummaryWriter on ``run_dir/tb``, or None when tensorboard is not installed."""
    if not has_tensorboard():
        return None
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(run_dir / "tb"), purge_step=purge_step)


# ----------------------------------------------------------------------------------------------- the clock
class Clock:
    """Wall-clock seconds of a run summed over its resumes (kept in the checkpoint's state.json), and the
    part of them spent on evaluations during training (which ``time/train_s`` leaves out)."""

    def __init__(self, before: float = 0.0, eval_before: float = 0.0) -> None:
        self.before = before
        self.start = time.monotonic()
        self.eval_s = eval_before

    def elapsed(self) -> float:
        return self.before + time.monotonic() - self.start

    def training(self) -> float:
        return self.elapsed() - self.eval_s

    @classmethod
    def resumed(cls, run_dir: Path) -> Clock:
        """A clock that goes on from the last checkpoint's seconds (all, and those spent evaluating)."""
        state = Path(run_dir) / "checkpoint" / "state.json"
        if not state.is_file():
            return cls()
        data = json.loads(state.read_text())
        return cls(_elapsed_before(run_dir, data), float(data.get("eval_s", 0.0)))


def _elapsed_before(run_dir: Path, state: dict[str, Any]) -> float:
    """Seconds spent before the last checkpoint; for checkpoints without the field, estimated from the last
    metrics row (its steps/s covers one process from step 0, which is what such runs had)."""
    if "elapsed_s" in state:
        return float(state["elapsed_s"])
    rows = read_table(Path(run_dir) / "metrics.csv")
    if not rows:
        return 0.0
    step, sps = float(rows[-1]["step"]), float(rows[-1]["train/sps"])
    return min(step, state["num_timesteps"]) / sps if sps > 0 else 0.0


# -------------------------------------------------------------------------------------------- the records
def discard_records(run_dir: Path) -> None:
    """A start from scratch in a directory whose earlier attempt died before its first checkpoint: that
    attempt's rows and TensorBoard events describe a policy that no longer exists."""
    for table in TABLES:
        (run_dir / table).unlink(missing_ok=True)
    if (run_dir / "tb").is_dir():
        shutil.rmtree(run_dir / "tb")


def drop_records_after(run_dir: Path, step: int) -> None:
    """The table rows written after the checkpoint a resume starts from (the run repeats those samples)."""
    for table in TABLES:
        drop_rows_after(run_dir / table, step)


# ------------------------------------------------------------------------------------------ checkpoints
def save_final(run_dir: Path, agent: Agent, config: TrainConfig) -> None:
    """``final/``: the model and normaliser, and the replay buffer hard-linked from the checkpoint just
    written at the same step (writing a 300k-transition buffer again costs seconds and 0.5 GB of disk)."""
    final = run_dir / "final"
    agent.save(final, replay_buffer=False)
    # Safe because checkpoints are never written in place (save_checkpoint builds checkpoint.tmp and renames
    # it): the linked file is not changed after this.
    if not config.keep_replay_buffer:
        return
    source, target = run_dir / NEWEST / BUFFER, final / BUFFER
    target.unlink(missing_ok=True)
    try:
        os.link(source, target)
    except OSError:  # a file system without hard links
        shutil.copy2(source, target)
    write_manifest(final)


# ------------------------------------------------------------------------- what a result scored (item 7)
def _sha256(*paths: Path) -> str:
    """SHA-256 of one file, or of the files' hashes in order."""
    hashes = []
    for path in paths:
        stat = os.stat(path)
        hashes.append(_file_sha256(str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size))
    return hashes[0] if len(hashes) == 1 else hashlib.sha256("".join(hashes).encode()).hexdigest()


@functools.lru_cache(maxsize=256)
def _file_sha256(path: str, _mtime_ns: int, _size: int) -> str:
    """A file's SHA-256, cached per (path, mtime, size): schedulers ask often whether results are current."""
    return file_sha256(path)


def policy_fingerprint(run_dir: Path, which: str = "final") -> dict[str, Any]:
    """What identifies the policy a result scores: its step, a hash of its saved weights and normaliser,
    and (SAR-RL) a hash of the run's basis. A retrained or refitted run gets new hashes, so results of the
    old one are seen to be stale (:func:`scored_matches`)."""
    run_dir = Path(run_dir)
    saved = run_dir / which
    state = saved / "state.json" if which == "checkpoint" else run_dir / "done.json"
    step = int(json.loads(state.read_text())["num_timesteps"]) if state.is_file() else None
    kept = run_dir / KEPT_BASIS
    return {
        "which": which,
        "step": step,
        "policy_sha256": _sha256(saved / "model.zip", saved / "obs_norm.npz"),
        "basis_sha256": _sha256(kept) if kept.is_file() else None,
    }


def exported(run_dir: Path) -> bool:
    """A finished run whose final weights were left behind by ``examples/export_results.py`` (its small
    files only): done.json without ``final/`` (a run whose weights are gone, not one being written: train()
    writes final/ before done.json)."""
    run_dir = Path(run_dir)
    return (run_dir / "done.json").is_file() and not (run_dir / "final").exists()


def scored_matches(scored: dict[str, Any] | None, run_dir: Path, which: str = "final") -> bool:
    """Whether a result's ``scored`` record names the policy now saved in ``run_dir`` (False for results
    that carry none: they predate the record, and nothing ties them to a policy)."""
    if not scored:
        return False
    keys: tuple[str, ...] = ("step", "policy_sha256", "basis_sha256")
    if which == "final" and exported(run_dir):
        # an exported run (docs/results, or a results folder seeded from it on a new machine) has no weights
        # to score again: its result stands for the step and basis it records
        keys = ("step", "basis_sha256")
        try:
            now = {"step": int(json.loads((run_dir / "done.json").read_text())["num_timesteps"])}
        except (OSError, ValueError, KeyError, TypeError):
            return False
        kept = run_dir / KEPT_BASIS
        now["basis_sha256"] = _sha256(kept) if kept.is_file() else None
        return all(scored.get(k) == now[k] for k in keys)
    try:
        now = policy_fingerprint(run_dir, which)
    except OSError:
        return False
    return all(scored.get(k) == now[k] for k in keys)
