"""Run phases in dependency order on a backend: skip what is done, retry what died, show one progress line.

One loop serves ``sar run`` (worker processes on this machine, :mod:`sar.experiments.runner`) and
``sar sweep`` (the same, or Ray tasks on a cluster, :mod:`sar.sweep.raybackend`); a backend only starts
phases and says how each ended. A phase whose worker died (killed, out of memory, node lost) or was told to
stop by someone else is started again, up to ``retries`` times; a training run then continues from its last
checkpoint (:func:`sar.train.train` resumes), so a retry repeats at most ``checkpoint_every`` samples and
overwrites nothing the finished part wrote. A phase that raised is not retried: it would raise again. A phase
that another live process holds (its phase lock, or its run directory: :class:`sar.errors.RunBusy`) has not
failed: it waits, and starts once that process lets go, without using up one of its retries.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import signal
import socket
import sys
import time
from collections.abc import Callable, Container, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from tqdm.auto import tqdm

from sar.deadline import Deadline, DeadlineReached
from sar.errors import RunBusy, RunInterrupted
from sar.experiments.phases import Phase, TrainPhase
from sar.files import read_jsonl
from sar.rundir import checkpoint_step


class Ending(StrEnum):
    """How one attempt at a phase ended."""

    DONE = "done"
    FAILED = "failed"
    """The phase raised (a bug or bad input): not retried."""
    CRASHED = "crashed"
    """Its worker died: killed, out of memory, node lost. Retried from the last checkpoint."""
    INTERRUPTED = "interrupted"
    """It checkpointed and stopped on request (SIGINT / SIGTERM / a Ray cancel)."""
    BUSY = "busy"
    """Another live process holds the phase or its run directory (:class:`sar.errors.RunBusy`); nothing
    ran. Started again once it is free, without counting as a retry."""


@dataclass(frozen=True)
class Ended:
    phase: Phase
    ending: Ending
    detail: str = ""


class Backend(Protocol):
    """Starts phases somewhere and reports how they ended; the scheduler decides what starts when."""

    capacity: int | None
    """Phases started at once (None: start every ready phase; the backend queues them)."""

    def submit(self, phase: Phase, attempt: int) -> None: ...

    def wait(self, timeout: float) -> list[Ended]:
        """Phases that ended, waiting up to ``timeout`` seconds for the first."""
        ...

    def running(self) -> list[Phase]:
        """Submitted phases that have started (a cluster may still be queueing the others)."""
        ...

    def interrupt(self) -> None:
        """Ask every submitted phase to checkpoint and stop (queued ones are dropped)."""
        ...


@runtime_checkable
class Stoppable(Protocol):
    """A backend that can stop one running phase, which checkpoints (the local one): :func:`schedule` gives
    its slot to a phase that fits before a deadline."""

    def stop(self, phase: Phase) -> bool:
        """Tell ``phase`` to checkpoint and stop; whether it was told (not when it has ended)."""
        ...


# ---------------------------------------------------------------- one attempt, in the worker
ATTEMPTS_FILE = "attempts.jsonl"


def attempts_path(phase: Phase) -> Path:
    """``attempts.jsonl`` beside the phase's log: one line when an attempt starts, one when it ends."""
    return Path(phase.log_path).parent / ATTEMPTS_FILE


def read_attempts(phase: Phase) -> list[dict[str, Any]]:
    return read_jsonl(attempts_path(phase))


def _record(phase: Phase, entry: dict[str, Any]) -> None:
    path = attempts_path(phase)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        f.write(json.dumps({**entry, "at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}) + "\n")


def lock_path(phase: Phase) -> Path:
    """The phase's lock file, ``.attempt.lock`` beside ``attempts.jsonl``: held while an attempt runs."""
    return attempts_path(phase).with_name(".attempt.lock")


@contextlib.contextmanager
def _phase_lock(phase: Phase) -> Iterator[None]:
    """One process per phase at a time, whichever sweep or run started it (an advisory lock the OS drops
    when the process dies).

    Raises:
        RunBusy: another live process holds it.
    """
    path = lock_path(phase)
    with open(path, "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunBusy(f"{phase.key} is being run by another process; wait for it or stop it") from None
        yield


def _held_elsewhere(phase: Phase) -> bool:
    """Whether another process holds the phase's lock now (tried and let go at once; a missing lock file
    is nobody's)."""
    try:
        fd = os.open(lock_path(phase), os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:  # a file system without flock: let the worker find out
        return False
    finally:
        os.close(fd)  # also lets go of the lock if it was taken
    return False


BUSY_MARK = "RunBusy: "
"""How a RunBusy reads in an error's text, for a backend that hands the exception back only as text."""


def is_busy(error: BaseException | str | None) -> bool:
    """Whether ``error`` says the phase or its run directory is held by another live process: a
    :class:`sar.errors.RunBusy`, also as the cause of a wrapper (Ray's ``RayTaskError.cause``,
    ``raise ... from``), or the last line of its text when only that came back
    (``sar.errors.RunBusy: ...``, ``RunBusy: ...``)."""
    seen: set[int] = set()
    while isinstance(error, BaseException) and id(error) not in seen:
        if isinstance(error, RunBusy):
            return True
        seen.add(id(error))
        error = getattr(error, "cause", None) or error.__cause__
    if isinstance(error, str):
        lines = error.strip().splitlines()
        last = lines[-1].strip() if lines else ""
        return last.startswith(BUSY_MARK) or last.startswith("sar.errors." + BUSY_MARK)
    return False


def run_attempt(
    phase: Phase,
    attempt: int,
    *,
    threads: int,
    cores: list[int] | None = None,
    log_path: str | None = None,
    node: str | None = None,
) -> Ending:
    """Run one attempt of ``phase`` in this (worker) process and record it in ``attempts.jsonl`` (with
    ``node``, the cluster node's address, when a backend knows it).

    Returns DONE, INTERRUPTED, or BUSY when another live process holds the phase or its run directory
    (:class:`sar.errors.RunBusy`); anything else the phase raises is recorded and raised again.
    """
    if log_path is not None:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        log = open(log_path, "a", buffering=1)  # lives as long as the (single-use) worker process
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        sys.stdout = sys.stderr = log
    if cores:
        os.sched_setaffinity(0, cores)
    import torch

    torch.set_num_threads(max(1, threads))
    run_dir = phase.run_dir if isinstance(phase, TrainPhase) else None
    start = time.monotonic()
    _record(
        phase,
        {
            "attempt": attempt,
            "event": "start",
            "host": socket.gethostname(),
            **({"node": node} if node else {}),
            "pid": os.getpid(),
            "from_step": (checkpoint_step(Path(run_dir)) or 0) if run_dir is not None else 0,
        },
    )

    def end(ending: Ending, detail: str = "") -> Ending:
        entry = {"attempt": attempt, "event": "end", "ending": ending.value}
        _record(phase, {**entry, "wall_s": round(time.monotonic() - start, 1), "detail": detail})
        return ending

    try:
        with _phase_lock(phase):
            if not phase.done():  # another invocation may have finished it meanwhile
                phase.run()
    except (RunInterrupted, KeyboardInterrupt) as exc:
        print(f"interrupted: {exc}", file=sys.stderr)
        return end(Ending.INTERRUPTED, str(exc))
    except BaseException as exc:
        if is_busy(exc):
            print(f"busy: {exc}", file=sys.stderr)
            return end(Ending.BUSY, str(exc))
        end(Ending.FAILED, f"{type(exc).__name__}: {exc}")
        raise
    return end(Ending.DONE)


# ---------------------------------------------------------------- the loop, in the driver
BUSY_WAIT_S = 10.0
"""How long a phase whose worker found it busy (another process holds its run directory) waits before it
is started again (a worker costs seconds to start; a phase whose own lock is taken costs nothing to look at,
and is looked at every round)."""

RECHECK_S = 60.0
"""With a deadline and every slot taken, how often :func:`schedule` looks for a running phase to stop in
favour of a ready one that fits (each look reads the running phases' metrics tables)."""

VISIBLE_WAIT_S = 60.0
"""How long a phase whose worker reported it done may take to show its output here (a shared file
system's attribute cache can hide a file another node just wrote for tens of seconds)."""


def _visible(phase: Phase, wait_s: float = VISIBLE_WAIT_S) -> bool:
    deadline = time.monotonic() + wait_s
    while not phase.done():
        if time.monotonic() > deadline:
            return False
        time.sleep(1.0)
    return True


@dataclass
class Outcome:
    """What happened to each phase in one invocation."""

    done: list[Phase]
    skipped: list[Phase]
    failed: list[Phase]
    blocked: list[Phase]
    pending: list[Phase] = field(default_factory=list)
    """Not finished because the invocation was stopped (the next one resumes them)."""
    tries: dict[Any, int] = field(default_factory=dict)
    """Attempts started in this invocation, per phase key."""
    details: dict[Any, str] = field(default_factory=dict)
    """Why a phase failed or was retried, per phase key."""
    busy: dict[Any, int] = field(default_factory=dict)
    """Of ``tries``, the attempts that found the phase held by another process (they use up no retry)."""
    waiting: dict[Any, str] = field(default_factory=dict)
    """Phases waiting now for another live process to let go of them, per key: what holds them."""

    def status(self, phase: Phase) -> str:
        for name, group in (("done", self.done), ("already done", self.skipped), ("FAILED", self.failed),
                            ("blocked", self.blocked)):  # fmt: skip
            if any(p.key == phase.key for p in group):
                return name
        return "waiting" if phase.key in self.waiting else "pending"


def cannot_start(phase: Phase) -> str | None:
    """Why ``phase`` cannot start although its needs are finished (a phase that has a ``cannot_start``
    says: a run whose weights it uses is finished but its weights are gone), or None."""
    check = getattr(phase, "cannot_start", None)
    return check() if check is not None else None


def cannot_start_line(phase: Phase) -> str | None:
    """The line a printed plan (``sar run``, ``sar sweep``, ``--dry-run``) puts under an unfinished phase
    that :func:`cannot_start`, or None."""
    reason = None if phase.done() else cannot_start(phase)
    return f"           cannot start: {reason}" if reason else None


def critical_path_order(phases: Sequence[Phase], priority: Mapping[Any, int] | None = None) -> list[Phase]:
    """``phases`` in the order a free slot should take them when several are ready: bookkeeping phases
    (no samples of their own: synergy fits, evaluations) first, being short and what others wait on or
    what a user waits for; then training phases by their critical path, the samples left in them plus the
    longest chain of training that waits on them, longest first (ties keep the plan's order). List order
    alone ran a recipe's 600k-sample RL-E2E transfer run last, after the 300k SAR-RL runs queued before it.
    ``priority`` (lower first; default 0) ranks groups of phases before that: a sweep's entries in file
    order (``order: file``), so that a campaign's items finish one after another. With a ``priority``,
    training already started (a metrics row) comes first within its rank, the one nearest its end first:
    a campaign stopped every few hours then finishes, and can export, the runs it has begun instead of
    spreading its cores over more of them.
    """
    keys = {p.key for p in phases}
    waiting: dict[Any, list[Phase]] = {p.key: [] for p in phases}
    for phase in phases:
        for need in phase.needs:
            if need in keys:
                waiting[need].append(phase)
    chain: dict[Any, int] = {}

    def length(phase: Phase) -> int:
        if phase.key not in chain:
            rest = max(0, phase.steps - phase.steps_done())
            chain[phase.key] = rest + max((length(p) for p in waiting[phase.key]), default=0)
        return chain[phase.key]

    rank = priority or {}

    def resumed(phase: Phase) -> tuple[bool, int]:
        """(not started, samples left): started training first, nearest its end first."""
        done = phase.steps_done() if priority is not None and phase.steps > 0 else 0
        return (done == 0, phase.steps - done if done else 0)

    return sorted(phases, key=lambda p: (p.steps > 0, rank.get(p.key, 0), resumed(p), -length(p)))


def fit_order(
    phases: Sequence[Phase], deadline: Deadline, retried: Container[Any] = ()
) -> tuple[list[Phase], dict[Any, bool]]:
    """``phases`` (in :func:`critical_path_order`) in the order free slots take them before ``deadline``:
    bookkeeping first as always, then a phase in ``retried``, then those expected to finish before the
    deadline, each group keeping its order (so by ``priority`` within it); and whether each fits. An
    earlier entry's run that cannot finish gains nothing from starting before a later entry's that can: it
    would stop at the deadline either way, and where the machine does not outlive the sitting its progress
    is lost. :func:`schedule` and the plan's forecast (:meth:`sar.sweep.Sweep.forecast`) both order so."""
    fitting = {p.key: deadline.fits(p) for p in phases}
    order = sorted(phases, key=lambda p: (p.steps > 0, p.key not in retried, not fitting[p.key]))
    return order, fitting


def schedule(
    phases: Sequence[Phase],
    backend: Backend,
    *,
    desc: str = "sar run",
    label: Callable[[Phase], str] = lambda p: str(p.key),
    retries: int = 2,
    poll_s: float = 1.0,
    show_bar: bool = True,
    busy_wait_s: float = BUSY_WAIT_S,
    on_event: Callable[[str, Phase, Outcome], None] | None = None,
    priority: Mapping[Any, int] | None = None,
    deadline: Deadline | None = None,
    recheck_s: float = RECHECK_S,
) -> Outcome:
    """Run ``phases`` on ``backend`` in dependency order and report what happened.

    With a ``deadline`` (:mod:`sar.deadline`), the running phases are stopped at its time as on SIGINT, and
    a free slot takes first a ready phase expected to finish before it (of those, by ``priority``), then,
    when none is ready, any. With every slot taken, every ``recheck_s`` a running phase that started as
    one that fits but is now expected to end after the deadline even at full speed (its estimate, made
    again as its speed on this machine is measured, :meth:`sar.sweep.Sweep.deadline`) is stopped when a
    ready phase that fits waits for a slot (a backend that can stop one phase, :class:`Stoppable`: the
    local one): it checkpoints and waits with the pending phases, behind those that fit, without using up
    a retry; each phase is stopped so once. A new machine's first choices rest on other machines' speeds,
    which have been 2-3x off (docs/sweeps.md).

    A phase another live process holds is not failed but waits: one whose phase lock is taken is not
    started until it is free (looked at every ``poll_s``); one whose worker found it busy (its run
    directory's lock, say) is started again after ``busy_wait_s``; neither uses up a retry. ``on_event``, if
    given, hears ``(event, phase, outcome)`` for each "start", "done", "retry", "waiting" (a phase found
    busy; said once until an attempt of it ends otherwise) and "failed".

    Raises:
        RunInterrupted: SIGINT / SIGTERM arrived; the running phases checkpointed and stopped.
        DeadlineReached: the deadline came with phases left; the running ones checkpointed and stopped.
    """
    if retries < 0:
        raise ValueError(f"retries must be >= 0; got {retries}")
    keys = {p.key for p in phases}
    finished = {p.key for p in phases if p.done()}
    skipped = [p for p in phases if p.key in finished]
    pending = critical_path_order([p for p in phases if p.key not in finished], priority)
    submitted: dict[Any, Phase] = {}
    outcome = Outcome(done=[], skipped=skipped, failed=[], blocked=[])
    failed_keys: set[Any] = set()
    not_before: dict[Any, float] = {}  # a phase its worker found busy: not started again before then
    announced: set[Any] = set()  # phases said to be busy (once, until one of their attempts ends otherwise)
    stop = {"requested": False}

    def notify(event: str, phase: Phase) -> None:
        if on_event is not None:
            on_event(event, phase, outcome)

    def wait_for(phase: Phase, detail: str) -> None:
        outcome.waiting[phase.key] = detail
        if phase.key not in announced:
            announced.add(phase.key)
            tqdm.write(
                f"busy   {label(phase)}: {detail}; it starts once that process lets go", file=sys.stderr
            )
            notify("waiting", phase)

    def on_signal(signum: int, _frame: Any) -> None:
        # only the flag: the loop tells the backend (every round, so a phase submitted while the signal
        # arrived is told too)
        if not stop["requested"]:
            tqdm.write(f"{desc}: stopping; running phases checkpoint first", file=sys.stderr)
        stop["requested"] = True

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    bar = tqdm(
        total=sum(p.steps for p in phases),
        unit="step",
        desc=desc,
        disable=not show_bar,
        mininterval=1.0 if sys.stderr.isatty() else 60.0,
        # resumed runs count from their checkpoint, so steps/s and ETA measure this invocation only
        initial=sum(p.steps for p in skipped) + sum(p.steps_done() for p in pending),
    )

    def start(phase: Phase) -> None:
        outcome.tries[phase.key] = outcome.tries.get(phase.key, 0) + 1
        attempt = len([a for a in read_attempts(phase) if a.get("event") == "start"]) + 1
        outcome.waiting.pop(phase.key, None)
        not_before.pop(phase.key, None)
        paused.discard(phase.key)
        backend.submit(phase, attempt)
        submitted[phase.key] = phase
        notify("start", phase)

    def choosing() -> Deadline | None:
        """The deadline, where it orders the ready phases: only where slots are few (the local backend); a
        backend without a capacity (Ray) is given every ready phase at once, and queues them itself."""
        return deadline if backend.capacity is not None and not stop["requested"] else None

    fitting: dict[Any, bool] = {}  # of the last ordering, for the start lines
    started_fitting: set[Any] = set()  # started as expected to finish before the deadline
    preempted: dict[Any, int] = {}  # phases stopped to give their slot to one that fits: their stops
    stopping: set[Any] = set()  # told so, still running: each has a ready phase waiting for its slot
    paused: set[Any] = set()  # stopped so, not started again since
    looked = {"at": time.monotonic()}

    def retried() -> set[Any]:
        """Phases started before, that go first again: not those waiting after a stop for one that fits."""
        return {key for key in outcome.tries if key not in paused}

    def by_fit() -> list[Phase]:
        """``pending`` in the order free slots take it: :func:`fit_order` with a deadline."""
        chooser = choosing()
        if chooser is None:
            return list(pending)
        if len(submitted) >= (backend.capacity or 0):
            return []  # no slot: spare the estimates (each reads a metrics table)
        order, fits = fit_order(pending, chooser, retried())
        fitting.clear()
        fitting.update(fits)
        return order

    def startable(phase: Phase) -> bool:
        """Whether the loop above would start ``phase`` now, were a slot free."""
        needs = [n for n in phase.needs if n in keys]
        return (
            all(n in finished for n in needs)
            and time.monotonic() >= not_before.get(phase.key, 0.0)
            and cannot_start(phase) is None
            and not _held_elsewhere(phase)
        )

    def preempt() -> None:
        """Stop running phases that will not finish before the deadline for ready ones that will (the
        docstring above)."""
        chooser = choosing()
        if chooser is None or not isinstance(backend, Stoppable) or len(submitted) < (backend.capacity or 0):
            return
        if time.monotonic() - looked["at"] < recheck_s:
            return
        looked["at"] = time.monotonic()
        late = [
            p
            for p in submitted.values()
            if p.key in started_fitting and p.key not in preempted and chooser.ends_after(p)
        ]
        if not late:
            return
        order, fits = fit_order(pending, chooser, retried())
        ready = [p for p in order if fits[p.key] and startable(p)][len(stopping) :]  # not those promised
        for running, waiting in zip(late, ready, strict=False):
            if not backend.stop(running):  # it has just ended: the loop below hears how
                continue
            tqdm.write(
                f"stop   {label(running)}: now expected to end after {chooser.text} at the speeds measured "
                f"since; its slot goes to {label(waiting)}, which ends before (it checkpoints, and resumes "
                "when nothing that ends before is ready)",
                file=sys.stderr,
            )
            preempted[running.key] = preempted.get(running.key, 0) + 1
            stopping.add(running.key)

    try:
        while pending or submitted:
            if deadline is not None and not stop["requested"] and deadline.passed():
                tqdm.write(
                    f"{desc}: {deadline.text} reached; running phases checkpoint first", file=sys.stderr
                )
                stop["requested"] = stop["deadline"] = True
            for phase in by_fit():
                if stop["requested"] or (backend.capacity is not None and len(submitted) >= backend.capacity):
                    break
                needs = [n for n in phase.needs if n in keys]
                if any(n in failed_keys for n in needs):
                    pending.remove(phase)
                    outcome.blocked.append(phase)
                    failed_keys.add(phase.key)
                    continue
                if all(n in finished for n in needs):
                    reason = cannot_start(phase)
                    if reason:  # it could only fail: said now, once, and its dependents blocked
                        pending.remove(phase)
                        failed_keys.add(phase.key)
                        outcome.failed.append(phase)
                        outcome.details[phase.key] = reason
                        tqdm.write(f"FAILED {label(phase)}: {reason}", file=sys.stderr)
                        notify("failed", phase)
                        continue
                    if time.monotonic() < not_before.get(phase.key, 0.0):
                        continue  # its worker found it busy a moment ago
                    if _held_elsewhere(phase):  # its lock is taken: leave it until it is free
                        wait_for(phase, f"{phase.key} is being run by another process")
                        continue
                    late = ""
                    if (chooser := choosing()) is not None and not fitting.get(phase.key, True):
                        late = f" (ends after {chooser.text}; nothing that ends before is ready)"
                    if chooser is not None and not late:  # marked afresh at each start
                        started_fitting.add(phase.key)
                    else:
                        started_fitting.discard(phase.key)
                    tqdm.write(f"start  {label(phase)}: {phase.describe()}{late}", file=sys.stderr)
                    pending.remove(phase)
                    start(phase)
            preempt()
            if not submitted:
                if stop["requested"] or not pending:
                    break
                if any(p.key in outcome.waiting for p in pending):
                    time.sleep(poll_s)  # nothing runs but what waits for another process: look again
                    continue
                # everything left waits on something outside this plan that is not done
                outcome.blocked.extend(pending)
                pending.clear()
                break
            if stop["requested"]:
                backend.interrupt()
            for ended in backend.wait(poll_s):
                phase = ended.phase
                del submitted[phase.key]
                was_stopped = phase.key in stopping
                stopping.discard(phase.key)
                busy = ended.ending is Ending.BUSY or (
                    ended.ending is Ending.FAILED and is_busy(ended.detail)
                )
                if busy:
                    outcome.busy[phase.key] = outcome.busy.get(phase.key, 0) + 1
                else:
                    announced.discard(phase.key)
                tries = (  # busy and stopped-for-another ones are free
                    outcome.tries[phase.key] - outcome.busy.get(phase.key, 0) - preempted.get(phase.key, 0)
                )
                if ended.ending is Ending.DONE and _visible(phase):
                    finished.add(phase.key)
                    outcome.done.append(phase)
                    tqdm.write(f"done   {label(phase)}", file=sys.stderr)
                    notify("done", phase)
                elif busy:  # another process holds it (its run directory, say): not an error; later
                    pending.insert(0, phase)
                    not_before[phase.key] = time.monotonic() + busy_wait_s
                    if not stop["requested"]:
                        wait_for(phase, ended.detail or "held by another process")
                elif stop["requested"] and ended.ending in (Ending.INTERRUPTED, Ending.CRASHED):
                    pending.append(phase)  # stopped on request: resumed by the next invocation
                elif ended.ending is Ending.INTERRUPTED and was_stopped:
                    paused.add(phase.key)  # stopped for a phase that fits: after those, from its checkpoint,
                    pending.append(phase)  # and before later entries' runs not started (order: file)
                    pending[:] = critical_path_order(pending, priority)
                elif ended.ending in (Ending.INTERRUPTED, Ending.CRASHED) and tries <= retries:
                    outcome.details[phase.key] = ended.detail
                    step = isinstance(phase, TrainPhase) and checkpoint_step(phase.run_dir)
                    since = f" from its checkpoint at step {step:,}" if step else " from the start"
                    tqdm.write(
                        f"retry  {label(phase)} ({tries}/{retries}){since}: {ended.ending.value}, "
                        f"{ended.detail}",
                        file=sys.stderr,
                    )
                    pending.insert(0, phase)
                    notify("retry", phase)
                else:
                    failed_keys.add(phase.key)
                    outcome.failed.append(phase)
                    detail = ended.detail or "it ended without writing its output"
                    if ended.ending in (Ending.CRASHED, Ending.INTERRUPTED):
                        detail = f"{ended.ending.value} {tries} times; last: {detail}"
                    outcome.details[phase.key] = detail
                    tqdm.write(f"FAILED {label(phase)}: {detail}", file=sys.stderr)
                    notify("failed", phase)
            progress = sum(p.steps if p.key in finished else p.steps_done() for p in phases)
            bar.update(max(progress - bar.n, 0))
            running = backend.running()
            shown = ((p, p.latest()) for p in running if getattr(p, "latest", None))  # one read each
            latest = [f"{label(p)} {text}" for p, text in shown if text]
            queued = len(submitted) - len(running)
            waiting = f" waiting {len(outcome.waiting)}" if outcome.waiting else ""
            if deadline is not None:
                waiting += f" until {deadline.text}"
            bar.set_postfix_str(
                f"done {len(finished)}/{len(phases)} running {len(running)} failed {len(outcome.failed)} "
                f"pending {len(pending) + queued}{waiting}" + (f" | {'; '.join(latest)}" if latest else ""),
                refresh=False,
            )
    finally:
        bar.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    outcome.pending = list(pending)
    if stop["requested"] and (pending or not stop.get("deadline")):  # a deadline after the last: finished
        kind = DeadlineReached if stop.get("deadline") else RunInterrupted
        at = f" at {deadline.text}" if deadline is not None and stop.get("deadline") else ""
        stopped = kind(f"{len(pending)} phases not finished{at}; run the same command again to resume them")
        stopped.outcome = outcome  # type: ignore[attr-defined]
        raise stopped
    return outcome
