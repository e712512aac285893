"""What a training run was made with: the software versions and the machine, per start and resume.

A long run can span machines: a campaign's runs are stopped on one machine and resumed on another
(docs/results.md), and what they learn depends on the simulator's version and on the CPU's arithmetic
(``precision: auto`` picks bf16 or fp32 by the CPU). So every start or resume of :func:`sar.train.train`
appends one line to the run's ``sessions.jsonl``: the step it starts from, the time, :func:`software` and
:func:`machine`; ``done.json`` keeps the finishing session's. The samples from step ``from_step`` of one
line to the next line's were made by that line's stack (a resume repeats the samples after its checkpoint,
so a session's work up to the next line's ``from_step`` is what counts).

Written by hand: nothing in the stack records this per resume (SB3 writes its system info into each
``model.zip``, but a checkpoint is replaced by the next one, so only the last session's survives, and an
export keeps no weights).
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import socket
import subprocess
import sys
import time
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

from sar.files import read_jsonl

SESSIONS_FILE = "sessions.jsonl"

PACKAGES = (
    "sar",
    "torch",
    "stable-baselines3",
    "sb3-contrib",
    "myosuite",
    "mujoco",
    "gymnasium",
    "numpy",
)
"""The distributions whose versions a session records (those not installed are left out)."""

ISA_FLAGS = ("amx_bf16", "avx512_bf16", "avx512f", "avx2")
"""The CPU features that decide ``precision: auto`` and the speed of its matrix products."""


def software() -> dict[str, str]:
    """Python's version and each installed distribution of :data:`PACKAGES`' version."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def _cpuinfo() -> dict[str, str] | None:
    """Each key of /proc/cpuinfo with its first non-empty value (the first processor's, on x86); None
    where the file cannot be read (not Linux)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return None
    fields: dict[str, str] = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if value.strip():
            fields.setdefault(key.strip(), value.strip())
    return fields


def cpu_info() -> tuple[str, set[str]]:
    """The CPU's model name and flags from /proc/cpuinfo (Linux); elsewhere ``platform``'s processor and no
    flags. Also what ``precision: auto`` reads (:func:`sar.agents.decide_precision`)."""
    fields = _cpuinfo()
    if fields is None:
        return platform.processor() or platform.machine(), set()
    return fields.get("model name") or platform.machine(), set(fields.get("flags", "").split())


def cpu_id() -> str | None:
    """The CPU's vendor, family, model and stepping from /proc/cpuinfo (e.g. ``AuthenticAMD family 26 model
    2 stepping 1``), None where it does not say. The model name alone does not tell machines apart: two VMs
    of this project, an AVX2 one and an AVX512-BF16 one of about twice its speed, both say ``AMD EPYC``."""
    fields = _cpuinfo() or {}
    parts = [fields.get("vendor_id")] + [
        f"{name} {fields[key]}"
        for key, name in (("cpu family", "family"), ("model", "model"), ("stepping", "stepping"))
        if key in fields
    ]
    return " ".join(p for p in parts if p) or None


BOOT_ID = Path("/proc/sys/kernel/random/boot_id")
"""Linux's identifier of this boot: one machine from its start to its stop. Every VM of this project is
called ``vm``, and two VMs of one CPU kind ran this project's training at 96 and 35.8 ms per update
(docs/sweeps.md), so neither the host name nor the CPU kind says that two sessions ran on one machine."""


def boot_id() -> str | None:
    """This boot's :data:`BOOT_ID`; None where there is none (not Linux)."""
    try:
        return BOOT_ID.read_text().strip() or None
    except OSError:
        return None


def same_boot(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two :func:`machine` records were made on one machine during one boot of it."""
    return bool(a.get("boot_id")) and a.get("boot_id") == b.get("boot_id")


def machine() -> dict[str, Any]:
    """The host, the CPU's model, its :func:`cpu_id`, which of :data:`ISA_FLAGS` it has, the cores this
    process may use, the OS and the :func:`boot_id`."""
    model, flags = cpu_info()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    record = {
        "host": socket.gethostname(),
        "cpu": model,
        "isa": [f for f in ISA_FLAGS if f in flags],
        "cores": cores,
        "os": platform.platform(),
    }
    if ident := cpu_id():
        record["cpu_id"] = ident
    if boot := boot_id():
        record["boot_id"] = boot
    return record


def cpu_kind(record: dict[str, Any]) -> str:
    """The kind of CPU a :func:`machine` record names, as one label: model, features and (where recorded)
    :func:`cpu_id`, e.g. ``AMD EPYC (avx512_bf16, avx512f, avx2; AuthenticAMD family 26 model 2 stepping
    1)``. Runs' speeds and wall-clock ratios compare only between runs of one kind (the sweep's estimate,
    ``benchmarks/time_to_result.py``); a record made before ``cpu_id`` was recorded is labelled without it,
    so it never passes for a kind that has one."""
    isa = ", ".join(record.get("isa", [])) or "no listed features"
    ident = f"; {record['cpu_id']}" if record.get("cpu_id") else ""
    return f"{record.get('cpu', 'unknown CPU')} ({isa}{ident})"


def same_kind(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two :func:`machine` records name one kind of CPU: the same model and features, and the same
    :func:`cpu_id` where both record one (a record made before it was recorded matches either)."""
    if (a.get("cpu"), list(a.get("isa", []))) != (b.get("cpu"), list(b.get("isa", []))):
        return False
    return not (a.get("cpu_id") and b.get("cpu_id")) or a["cpu_id"] == b["cpu_id"]


def distinct_kinds(records: Iterable[dict[str, Any]]) -> list[str]:
    """The kinds of CPU among :func:`machine` records, as sorted :func:`cpu_kind` labels. A record made
    before ``cpu_id`` was recorded folds into the one recorded kind it matches (:func:`same_kind`); where
    it matches none, or two (it could be either), it stays a kind of its own."""
    records = list(records)
    recorded = {cpu_kind(r): r for r in records if r.get("cpu_id")}
    kinds = set(recorded)
    for r in records:
        if not r.get("cpu_id") and sum(same_kind(r, k) for k in recorded.values()) != 1:
            kinds.add(cpu_kind(r))
    return sorted(kinds)


RESULTS_FOLDER = "docs/"
"""Tracked files under it are results (benchmarks write their JSON there), not code: :func:`commit`
does not count them as changes."""


def commit(where: str | Path | None = None, mark_changes: bool = True) -> str | None:
    """The short hash of the git checkout holding ``where`` (default: this package's folder), with
    ``+changes`` when a tracked file outside :data:`RESULTS_FOLDER` differs from that commit
    (``mark_changes``), ``+unknown`` when git could not say; None outside a checkout or without git."""
    cwd = Path(where) if where is not None else Path(__file__).parent

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(
                ["git", "--no-optional-locks", *args], capture_output=True, text=True, timeout=10, cwd=cwd
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout if out.returncode == 0 else None

    head = (git("rev-parse", "--short", "HEAD") or "").strip()
    if not head or not mark_changes:
        return head or None
    status = git("status", "--porcelain", "--untracked-files=no")  # paths relative to the checkout's root
    if status is None:
        return head + "+unknown"
    paths = (line[3:] for line in status.splitlines())  # porcelain v1: "XY path"
    return head + ("+changes" if any(p and not p.startswith(RESULTS_FOLDER) for p in paths) else "")


def measured_with(where: str | Path | None = None) -> dict[str, Any]:
    """What a benchmark's JSON records beside its numbers (docs/ cites a number with its command and its
    machine), taken when the JSON is written: when, the command line, the commit of the checkout at
    ``where`` (:func:`commit`; a benchmark passes its own folder), :func:`software` and :func:`machine`."""
    return {
        "at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "command": shlex.join(["python", *sys.argv]),
        "commit": commit(where),
        "software": software(),
        "machine": machine(),
    }


def record_session(run_dir: str | Path, from_step: int) -> dict[str, Any]:
    """Append this start or resume of the run in ``run_dir`` to its ``sessions.jsonl``; returns the line."""
    entry = {
        "from_step": int(from_step),
        "at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "software": software(),
        "machine": machine(),
    }
    path = Path(run_dir) / SESSIONS_FILE
    cut = path.is_file() and path.stat().st_size > 0 and not path.read_bytes().endswith(b"\n")
    with path.open("a") as f:
        f.write(("\n" if cut else "") + json.dumps(entry) + "\n")  # a line cut short keeps to itself
    return entry


def drop_sessions_after(run_dir: str | Path, step: int) -> None:
    """Forget the sessions that started after ``step``, the checkpoint a resume starts from: their samples
    are made again (a newer checkpoint was damaged and set aside), so they made nothing that stays."""
    path = Path(run_dir) / SESSIONS_FILE
    sessions = read_sessions(run_dir)
    kept = [s for s in sessions if int(s.get("from_step", 0)) <= step]
    if len(kept) < len(sessions):
        path.write_text("".join(json.dumps(s) + "\n" for s in kept))


def read_sessions(run_dir: str | Path) -> list[dict[str, Any]]:
    """The run's session lines, oldest first (a line cut short by a killed process is skipped)."""
    return read_jsonl(Path(run_dir) / SESSIONS_FILE)


def describe(sessions: list[dict[str, Any]]) -> str:
    """One line naming the distinct machines and simulator versions of ``sessions``, e.g. ``2 sessions on
    AMD EPYC (avx2); mujoco 4.0.1, torch 2.13.0+cpu``."""
    if not sessions:
        return "no session records"
    cpus = dict.fromkeys(cpu_kind(s.get("machine", {})) for s in sessions)

    def stack(versions: dict[str, str]) -> str:
        named = [f"{k} {versions[k]}" for k in ("mujoco", "torch") if k in versions]
        return ", ".join(named) or "versions unknown"

    stacks = dict.fromkeys(stack(s.get("software", {})) for s in sessions)
    n = len(sessions)
    return f"{n} session{'s' * (n != 1)} on {' / '.join(cpus)}; {' / '.join(stacks)}"
