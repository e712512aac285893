"""Execute phases on this machine: each in its own worker process, at most ``jobs`` at once.

Why processes: one SAC run barely uses a second core (its update is one core's matrix multiplies), but two
independent runs do add up (REFERENCE.md, measured here), so each worker is pinned to its own core(s) and
its torch threads limited to them. Workers are forked from a forkserver that has imported what every phase
imports (:data:`HEAVY`: torch, torch._dynamo, stable-baselines3, MyoSuite), so a phase starts in a fraction
of a second instead of paying those imports again (~7 s on the 2-core machines; docs/performance.md).
Scheduling (dependencies, skipping finished phases, retries of workers that died) is
:func:`sar.experiments.scheduler.schedule`'s; SIGINT / SIGTERM are passed to the workers, which checkpoint
and stop; the next invocation resumes them.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from sar.errors import SarError
from sar.experiments.phases import Phase
from sar.experiments.scheduler import Ended, Ending, Outcome, read_attempts, run_attempt, schedule
from sar.lifeline import die_with

INTERRUPTED_EXIT = 130
FORKSERVER_LOST = 255
"""What multiprocessing reports for a forked worker whose forkserver died (the status pipe ended)."""
BUSY_EXIT = 75
"""A worker whose phase another live process holds (EX_TEMPFAIL); its attempts.jsonl says so too."""
USER_ERROR_EXIT = 2
"""A worker whose phase stopped on a :class:`sar.errors.SarError` (what the CLI exits with for bad input)."""


PRELOAD = ("sar._forkserver_preload",)
"""What the forkserver imports before it forks any worker: :mod:`sar._forkserver_preload` blocks SIGINT and
SIGTERM in it, then imports :data:`HEAVY` once."""
HEAVY = ("numpy", "torch", "torch._dynamo", "stable_baselines3", "myosuite", "sar.train", "sar.runs")
"""What every phase imports before its first step. ``torch._dynamo`` because torch imports it lazily on the
first optimizer a process builds (``torch._disable_dynamo`` wraps ``Optimizer.__init__``): 3 s of every
training or evaluation phase here."""


def _context() -> mp.context.BaseContext:
    """The forkserver context with :data:`PRELOAD` where the platform has one, else spawn."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(PRELOAD))  # takes effect when this process' forkserver first starts
    return ctx


def _stop_on_sigterm(signum: int, _frame: object) -> None:
    """SIGTERM raises as Ctrl-C does, so that a phase with no handler of its own (an evaluation, a synergy
    recording) ends its attempt with an "interrupted" line in attempts.jsonl rather than dying without one;
    a training run installs its own handler (it checkpoints) and restores this one after."""
    raise KeyboardInterrupt(f"{signal.Signals(signum).name} before the phase finished")


def _worker(
    phase: Phase,
    attempt: int,
    cores: list[int] | None,
    threads: int,
    log_path: str | None,
    environ: dict[str, str] | None = None,
    cwd: str | None = None,
    submitter: int | None = None,
) -> None:
    """Entry point of a worker process. Forked from the forkserver, it takes the environment and working
    directory of the process that submitted it (``environ``, ``cwd``), not those the forkserver started
    with, and stops when that process (``submitter``, a pid) dies. It sets handlers for the signals the
    forkserver ignores and blocks (:mod:`sar._forkserver_preload`; SIGINT and SIGTERM both interrupt) and
    unblocks them; one that came meanwhile is delivered now."""
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _stop_on_sigterm)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
        if environ is not None:
            os.environ.clear()
            os.environ.update(environ)
        if cwd is not None:
            os.chdir(cwd)
        die_with(submitter)  # SIGTERM: the phase checkpoints and stops, as on Ctrl-C
        ending = run_attempt(phase, attempt, threads=threads, cores=cores, log_path=log_path)
    except KeyboardInterrupt:  # Ctrl-C reached the worker before its phase started
        ending = Ending.INTERRUPTED
    except SarError as exc:  # bad input, said in one line (its attempt's record has it too), not a traceback
        print(f"sar: {exc}", file=sys.stderr)
        raise SystemExit(USER_ERROR_EXIT) from None
    finally:  # the attempt's end is recorded: a later signal (a second Ctrl-C while an evaluation's pool
        for sig in (signal.SIGINT, signal.SIGTERM):  # winds down) must not turn the exit into a traceback
            signal.signal(sig, signal.SIG_IGN)
    if ending is Ending.INTERRUPTED:
        raise SystemExit(INTERRUPTED_EXIT)
    if ending is Ending.BUSY:
        raise SystemExit(BUSY_EXIT)


def _core_slots(jobs: int) -> list[list[int]] | None:
    """Split this process' CPUs into ``jobs`` disjoint groups, or None when there are fewer CPUs than jobs."""
    cpus = sorted(os.sched_getaffinity(0))
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1; got {jobs}")
    if len(cpus) < jobs:
        return None
    per = len(cpus) // jobs
    return [cpus[i * per : (i + 1) * per] for i in range(jobs)]


class LocalBackend:
    """Spawned worker processes, each pinned to its own group of this machine's cores.

    With ``logs=False`` a worker writes to this terminal (``sar run --jobs 1``); otherwise to its phase's
    ``log.txt``.
    """

    def __init__(self, jobs: int, *, logs: bool = True) -> None:
        self.capacity = jobs
        self.slots = _core_slots(jobs)
        # more jobs than CPUs: no pinning, one thread each (the OS shares the cores)
        self.threads = len(self.slots[0]) if self.slots else 1
        self.free = list(range(jobs))
        self.logs = logs
        self.procs: dict[object, tuple[Phase, mp.process.BaseProcess, int, int]] = {}
        self.stopping = False
        self.signalled: set[object] = set()
        self.ctx = _context()
        self.unstarted: list[Ended] = []
        """Phases whose worker could not be started, reported by the next :meth:`wait`."""

    def submit(self, phase: Phase, attempt: int) -> None:
        slot = self.free.pop(0)
        log = str(phase.log_path) if self.logs else None
        cores = self.slots[slot] if self.slots else None
        args = (phase, attempt, cores, self.threads, log, dict(os.environ), os.getcwd(), os.getpid())
        proc = self.ctx.Process(target=_worker, args=args, daemon=False)
        try:
            proc.start()
        except (EOFError, OSError) as exc:  # the forkserver died while starting (a signal, a failed import)
            self.free.insert(0, slot)
            self.unstarted.append(Ended(phase, Ending.CRASHED, f"its worker did not start: {exc!r}"))
            return
        self.procs[phase.key] = (phase, proc, slot, attempt)
        self.signalled.discard(phase.key)  # a new worker: not yet told to stop

    def wait(self, timeout: float) -> list[Ended]:
        ended, self.unstarted = self.unstarted, []
        if ended:
            return ended
        sentinels = [proc.sentinel for _, proc, _, _ in self.procs.values()]
        if sentinels:
            mp.connection.wait(sentinels, timeout)
        for key, (phase, proc, slot, attempt) in list(self.procs.items()):
            if proc.is_alive():
                continue
            proc.join()
            del self.procs[key]
            self.free.append(slot)
            ended.append(Ended(phase, *self._ending(proc.exitcode, phase, attempt)))
        return ended

    def _ending(self, code: int | None, phase: Phase, attempt: int = 0) -> tuple[Ending, str]:
        where = f"; see {phase.log_path}" if self.logs else ""
        if code == 0:
            return Ending.DONE, ""
        if code == BUSY_EXIT:  # the attempt's record says so too, unless the phase itself exited 75
            record = _end_record(phase, attempt)
            if record.get("ending") == Ending.BUSY.value:
                return Ending.BUSY, str(record.get("detail", ""))
        stopped = (self.stopping or phase.key in self.signalled) and (
            code == -signal.SIGTERM or _end_record(phase, attempt).get("ending") == Ending.INTERRUPTED.value
        )  # told to stop, and it recorded so: whatever its exit code says
        if code == INTERRUPTED_EXIT or stopped:
            return Ending.INTERRUPTED, "the worker checkpointed and stopped"
        if code is not None and code < 0:
            return Ending.CRASHED, f"worker killed by {signal.Signals(-code).name}"
        if code == FORKSERVER_LOST:
            return Ending.CRASHED, "its forkserver was killed (the worker checkpoints and stops)"
        record = _end_record(phase, attempt)  # what the phase raised, if it got as far as recording it
        if record.get("ending") == Ending.FAILED.value and record.get("detail"):
            return Ending.FAILED, f"{record['detail']}{where}"
        return Ending.FAILED, f"exit {code}{where}"

    def running(self) -> list[Phase]:
        return [phase for phase, _, _, _ in self.procs.values()]

    def stop(self, phase: Phase) -> bool:
        """SIGTERM ``phase``'s worker once (it checkpoints and exits 130); the others go on. Whether it was
        sent (not to a worker that has ended, or was told already)."""
        entry = self.procs.get(phase.key)
        if entry is None or phase.key in self.signalled:
            return False
        proc = entry[1]
        if proc.pid is None or not proc.is_alive():
            return False
        os.kill(proc.pid, signal.SIGTERM)
        self.signalled.add(phase.key)
        return True

    def interrupt(self) -> None:
        """SIGTERM each running worker once (it checkpoints and exits 130)."""
        self.stopping = True
        for key, (_, proc, _, _) in self.procs.items():
            if key not in self.signalled and proc.pid is not None and proc.is_alive():
                os.kill(proc.pid, signal.SIGTERM)
                self.signalled.add(key)


def _end_record(phase: Phase, attempt: int) -> dict:
    """The end line of ``attempt`` in the phase's attempts.jsonl ({} if it has none)."""
    ends = [a for a in read_attempts(phase) if a.get("event") == "end" and a.get("attempt") == attempt]
    return ends[-1] if ends else {}


def execute(
    phases: Sequence[Phase],
    jobs: int = 1,
    *,
    root: Path | None = None,
    poll_s: float = 1.0,
    retries: int = 2,
    desc: str = "sar run",
    show_bar: bool | None = None,
) -> Outcome:
    """Run ``phases`` (in dependency order, at most ``jobs`` at once) and report what happened.

    With ``jobs == 1`` a worker writes to this terminal; with more, each writes to its phase's ``log.txt`` and
    one progress line here shows all of them. A worker that dies is started again (``retries`` times).

    Raises:
        RunInterrupted: SIGINT / SIGTERM arrived; the running phases checkpointed and stopped.
    """

    def label(phase: Phase) -> str:
        return str(Path(phase.key).relative_to(root)) if root is not None else str(phase.key)

    logs = jobs > 1 if show_bar is None else show_bar
    return schedule(
        phases,
        LocalBackend(jobs, logs=logs),
        desc=desc,
        label=label,
        retries=retries,
        poll_s=poll_s,
        show_bar=logs,
    )
