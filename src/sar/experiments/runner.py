"""Execute phases on this machine: each in its own worker process, at most ``jobs`` at once.

Why processes: one SAC run barely uses a second core (its update is one core's matrix multiplies), but two
independent runs do add up (REFERENCE.md, measured here), so each worker is pinned to its own core(s) and
its torch threads limited to them. A phase starts when the phases it needs are done; finished phases are
skipped; a phase whose input failed is reported as blocked. SIGINT / SIGTERM are passed to the workers, which
checkpoint and stop; the next invocation resumes them.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from sar.experiments.phases import Phase
from sar.train import RunInterrupted


@dataclass
class Outcome:
    """What happened to each phase in one invocation."""

    done: list[Phase]
    skipped: list[Phase]
    failed: list[Phase]
    blocked: list[Phase]


def _die_with_parent() -> None:
    """Linux: SIGTERM this worker when `sar run` dies, even by kill -9 (the worker then checkpoints)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _worker(phase: Phase, cores: list[int] | None, threads: int, log_path: str | None) -> None:
    """Entry point of a worker process (spawned: a fresh interpreter)."""
    _die_with_parent()
    if log_path is not None:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        log = open(log_path, "a", buffering=1)  # lives as long as the process
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        sys.stdout = sys.stderr = log
    if cores:
        os.sched_setaffinity(0, cores)
    import torch

    torch.set_num_threads(threads)
    try:
        phase.run()
    except RunInterrupted as exc:
        print(f"interrupted: {exc}", file=sys.stderr)
        raise SystemExit(130) from None


def _core_slots(jobs: int) -> list[list[int]] | None:
    """Split this process' CPUs into ``jobs`` disjoint groups, or None when there are fewer CPUs than jobs."""
    cpus = sorted(os.sched_getaffinity(0))
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1; got {jobs}")
    if len(cpus) < jobs:
        return None
    per = len(cpus) // jobs
    return [cpus[i * per : (i + 1) * per] for i in range(jobs)]


def execute(
    phases: Sequence[Phase], jobs: int = 1, *, root: Path | None = None, poll_s: float = 1.0
) -> Outcome:
    """Run ``phases`` (in dependency order, at most ``jobs`` at once) and report what happened.

    With ``jobs == 1`` a worker writes to this terminal; with more, each writes to its phase's ``log.txt`` and
    one progress line here shows all of them.

    Raises:
        RunInterrupted: SIGINT / SIGTERM arrived; the running phases checkpointed and stopped.
    """
    slots = _core_slots(jobs)
    # more jobs than CPUs: no pinning, one thread each (the OS shares the cores)
    threads = len(slots[0]) if slots else 1
    keys = {p.key for p in phases}
    finished = {p.key for p in phases if p.done()}
    skipped = [p for p in phases if p.key in finished]
    pending = [p for p in phases if p.key not in finished]
    running: dict[Any, tuple[Phase, mp.process.BaseProcess, int]] = {}
    free = list(range(jobs))
    outcome = Outcome(done=[], skipped=skipped, failed=[], blocked=[])
    failed_keys: set[Path] = set()
    ctx = mp.get_context("spawn")
    stop = {"requested": False}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["requested"] = True
        for _, proc, _ in running.values():
            if proc.pid is not None:
                os.kill(proc.pid, signal.SIGTERM)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    total = sum(p.steps for p in phases)
    bar = tqdm(
        total=total,
        unit="step",
        desc="sar run",
        disable=jobs == 1,
        mininterval=1.0 if sys.stderr.isatty() else 60.0,
        # resumed runs count from their checkpoint, so steps/s and ETA measure this invocation only
        initial=sum(p.steps for p in skipped) + sum(p.steps_done() for p in pending),
    )

    def label(phase: Phase) -> str:
        return str(Path(phase.key).relative_to(root)) if root is not None else str(phase.key)

    try:
        while pending or running:
            for phase in list(pending):
                if stop["requested"] or not free:
                    break
                needs = [n for n in phase.needs if n in keys]
                if any(n in failed_keys for n in needs):
                    pending.remove(phase)
                    outcome.blocked.append(phase)
                    failed_keys.add(phase.key)
                    continue
                if all(n in finished for n in needs):
                    slot = free.pop(0)
                    log = str(phase.log_path) if jobs > 1 else None
                    tqdm.write(f"start  {label(phase)}: {phase.describe()}", file=sys.stderr)
                    proc = ctx.Process(
                        target=_worker,
                        args=(phase, slots[slot] if slots else None, threads, log),
                        daemon=False,
                    )
                    proc.start()
                    running[phase.key] = (phase, proc, slot)
                    pending.remove(phase)
            if not running:
                if stop["requested"] or not pending:
                    break
                # everything left waits on something outside this plan that is not done
                outcome.blocked.extend(pending)
                break
            time.sleep(poll_s)
            for key, (phase, proc, slot) in list(running.items()):
                if proc.is_alive():
                    continue
                proc.join()
                del running[key]
                free.append(slot)
                if proc.exitcode == 0 and phase.done():
                    finished.add(key)
                    outcome.done.append(phase)
                    tqdm.write(f"done   {label(phase)}", file=sys.stderr)
                elif proc.exitcode == 130 or (stop["requested"] and proc.exitcode == -signal.SIGTERM):
                    pending.append(phase)  # stopped on request: resumed by the next invocation
                else:
                    failed_keys.add(key)
                    outcome.failed.append(phase)
                    where = f"; see {phase.log_path}" if jobs > 1 else ""
                    tqdm.write(f"FAILED {label(phase)} (exit {proc.exitcode}){where}", file=sys.stderr)
            progress = sum(p.steps if p.key in finished else p.steps_done() for p in phases)
            bar.update(max(progress - bar.n, 0))
            latest = [
                f"{label(p)} {p.latest()}"
                for p, _, _ in running.values()
                if getattr(p, "latest", None) and p.latest()
            ]
            bar.set_postfix_str(
                f"done {len(finished)}/{len(phases)} running {len(running)} failed {len(outcome.failed)}"
                + (f" | {'; '.join(latest)}" if latest else ""),
                refresh=False,
            )
    finally:
        bar.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if stop["requested"]:
        raise RunInterrupted(f"{len(pending)} phases not finished; run the same command again to resume them")
    return outcome
