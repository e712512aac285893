"""User errors are one line, bugs keep their traceback, and a phase another process holds waits, not fails."""

from __future__ import annotations

import dataclasses
import fcntl
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import mixed_sources
from sar import ActivationSet, Probe, SynergyBasis, cli
from sar.errors import RunBusy, SarError
from sar.experiments.phases import FilePhase, SubsetPhase
from sar.experiments.runner import BUSY_EXIT, LocalBackend, _core_slots
from sar.experiments.scheduler import Ending, is_busy, lock_path, read_attempts, schedule


def sar(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sar.cli", *args], capture_output=True, text=True, timeout=300
    )


def one_line(result: subprocess.CompletedProcess) -> str:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


def raised(fn, *args, **kwargs) -> BaseException:
    try:
        fn(*args, **kwargs)
    except BaseException as exc:
        return exc
    raise AssertionError(f"{fn} raised nothing")


# ---------------------------------------------------------------- the CLI
def test_user_errors_are_one_line_exit_2(tmp_path):
    line = one_line(sar("run", "hand", "--out", str(tmp_path), "--dry-run"))
    assert line.startswith("sar: error: unknown experiment 'hand'; choose one of reorient")
    missing = tmp_path / "nope" / "config.yaml"
    assert str(missing) in one_line(sar("train", "--config", str(missing)))
    # an OS error on a path the user named: the path and the OS's reason
    data, _, _ = mixed_sources(frames=400)
    acts = ActivationSet(data.astype(np.float32), np.zeros(4), np.full(4, 100), "synthetic-v0", Probe.MUSCLE)
    acts.save(tmp_path / "acts.npz")
    (tmp_path / "file").write_text("not a folder")
    line = one_line(
        sar("fit", str(tmp_path / "acts.npz"), "--n", "3", "-o", str(tmp_path / "file" / "s.npz"))
    )
    assert line.startswith(f"sar: error: {tmp_path / 'file'}: ")


def test_a_bad_option_is_still_clicks_usage_error_exit_2():
    result = sar("run", "reorient", "--jobs", "0")
    assert result.returncode == 2 and "Traceback" not in result.stderr and "--jobs" in result.stderr


def test_what_counts_as_a_user_error():
    # SarError anywhere, a ValueError raised by sar's own code, an OS error on a path: one line
    assert cli.user_error(SarError("bad config; fix it\nmore")) == "bad config; fix it"
    assert cli.user_error(raised(_core_slots, 0)) == "jobs must be >= 1; got 0"
    missing = raised(open, "/nonexistent/x.yaml")
    assert cli.user_error(missing) == "/nonexistent/x.yaml: No such file or directory"
    # bugs: raised inside a library, by a builtin sar code called, or not a ValueError / TypeError at all
    in_numpy = raised(np.reshape, np.zeros(3), (2,))
    assert isinstance(in_numpy, ValueError) and cli.user_error(in_numpy) is None
    from sar.report.stats import bootstrap_mean

    builtin_in_sar = raised(bootstrap_mean, ["a"])  # np.asarray(..., dtype=float) on a sar line
    assert isinstance(builtin_in_sar, ValueError) and cli.user_error(builtin_in_sar) is None
    from sar.experiments.scheduler import critical_path_order

    attribute = raised(critical_path_order, [object()])  # an AttributeError in sar's own code: a bug
    assert isinstance(attribute, AttributeError) and cli.user_error(attribute) is None
    assert cli.user_error(raised(lambda: 1 / 0)) is None
    assert cli.user_error(ConnectionRefusedError(111, "Connection refused")) is None  # no path
    assert cli.user_error(ValueError("constructed, never raised")) is None


def test_main_keeps_a_bugs_traceback(monkeypatch, capsys):
    def numpy_bug() -> None:
        np.reshape(np.zeros(3), (2,))

    monkeypatch.setattr(cli, "app", numpy_bug)
    with pytest.raises(ValueError, match="cannot reshape"):
        cli.main()  # propagates: Python prints the traceback

    def sar_bug() -> None:
        raise RuntimeError("a bug in sar")

    monkeypatch.setattr(cli, "app", sar_bug)
    with pytest.raises(RuntimeError, match="a bug in sar"):
        cli.main()

    def user() -> None:
        raise RunBusy("runs/x is being trained by another process; wait or stop it")

    monkeypatch.setattr(cli, "app", user)
    with pytest.raises(SystemExit) as stopped:
        cli.main()
    assert stopped.value.code == 2
    assert (
        capsys.readouterr().err == "sar: error: runs/x is being trained by another process; wait or stop it\n"
    )


# ---------------------------------------------------------------- the scheduler and busy phases
class Holder:
    """Another live process holding ``path``'s lock (flock, as the scheduler's and a run's locks) until
    :meth:`release`."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        script = (
            "import fcntl, sys\n"
            f"f = open({str(path)!r}, 'a+')\n"
            "fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)\n"
            "print('held', flush=True)\n"
            "sys.stdin.read()\n"
        )
        self.proc = subprocess.Popen(
            [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        assert self.proc.stdout is not None and self.proc.stdout.readline() == "held\n"

    def release(self) -> None:
        if self.proc.poll() is None:
            assert self.proc.stdin is not None
            self.proc.stdin.close()  # it exits, and the OS lets go of its lock
            self.proc.wait(timeout=60)


@pytest.fixture
def subset(tmp_path) -> SubsetPhase:
    """The cheapest real phase: the first 3 synergies of a basis fitted on synthetic data."""
    (tmp_path / "syn").mkdir()
    SynergyBasis.fit(mixed_sources(frames=1000)[0], 6).save(tmp_path / "syn" / "synergies.npz")
    return SubsetPhase(tmp_path / "syn", tmp_path / "first3", 3)


def test_a_phase_whose_lock_is_taken_waits_and_then_runs(subset):
    holder = Holder(lock_path(subset))
    seen = []

    def on_event(event, phase, outcome):
        seen.append(event)
        if event == "waiting":  # reported as waiting, not failed; nothing was started for it
            assert outcome.status(phase) == "waiting" and not outcome.failed and not outcome.tries
            assert not subset.done()
            holder.release()

    try:
        outcome = schedule(
            [subset], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False, on_event=on_event
        )
    finally:
        holder.release()
    assert seen == ["waiting", "start", "done"]
    assert [p.key for p in outcome.done] == [subset.key] and not outcome.failed and subset.done()
    assert outcome.tries == {subset.key: 1} and not outcome.busy and not outcome.waiting


@dataclasses.dataclass(frozen=True)
class RunDirPhase(FilePhase):
    """Like a training phase: takes its run directory's lock (``key.parent/run.lock``) inside the worker and
    raises RunBusy when another process holds it, as :func:`sar.train.train` does."""

    steps: int = 1

    def run(self) -> None:
        with open(self.key.parent / "run.lock", "a+") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RunBusy(
                    f"{self.key.parent} is being trained by another process; wait or stop it"
                ) from None
            self.key.write_text("done")


def test_a_phase_whose_run_directory_is_busy_is_retried_without_using_a_retry(tmp_path):
    phase = RunDirPhase(tmp_path / "run" / "out")
    holder = Holder(tmp_path / "run" / "run.lock")
    seen = []

    def on_event(event, p, outcome):
        seen.append(event)
        if event == "waiting":
            assert outcome.status(p) == "waiting" and not outcome.failed and outcome.busy == {p.key: 1}
            holder.release()

    try:
        outcome = schedule(
            [phase], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False, busy_wait_s=0.0,
            on_event=on_event,
        )  # fmt: skip
    finally:
        holder.release()
    assert seen == ["start", "waiting", "start", "done"]
    assert [p.key for p in outcome.done] == [phase.key] and not outcome.failed  # retries=0: none was used
    assert outcome.tries == {phase.key: 2} and outcome.busy == {phase.key: 1}
    ends = [(r["attempt"], r["ending"]) for r in read_attempts(phase) if r["event"] == "end"]
    assert ends == [(1, "busy"), (2, "done")]
    assert "is being trained by another process" in read_attempts(phase)[1]["detail"]


def test_busy_is_recognised_however_it_comes_back(tmp_path):
    busy = RunBusy("runs/x is being run by another process")
    assert is_busy(busy) and not is_busy(ValueError("RunBusy: not really"))

    class RayTaskError(Exception):  # Ray hands the phase's exception back as .cause of its own
        def __init__(self, cause: BaseException) -> None:
            super().__init__(f"ray task failed\n{type(cause).__name__}: {cause}")
            self.cause = cause

    assert is_busy(RayTaskError(busy)) and not is_busy(RayTaskError(ValueError("x")))
    try:
        raise SarError("wrapped") from busy
    except SarError as exc:
        assert is_busy(exc)
    assert is_busy("Traceback (most recent call last):\n  ...\nsar.errors.RunBusy: runs/x is being run")
    assert is_busy("RunBusy: runs/x is being trained by another process")
    assert not is_busy("exit 1; see runs/x/log.txt") and not is_busy(None)
    # a worker that exits 75 is busy only if its attempt's record says so (the phase may exit 75 itself)
    phase = RunDirPhase(tmp_path / "p" / "out")
    assert LocalBackend(1)._ending(BUSY_EXIT, phase, 1)[0] is Ending.FAILED
