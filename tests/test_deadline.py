"""``sar sweep --until``: a time to stop by, and what free cores take first before it (sar.deadline)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from datetime import datetime, timedelta
from pathlib import Path

import pytest

from sar.deadline import Deadline, DeadlineReached, parse_until
from sar.errors import SarError
from sar.experiments.phases import FilePhase
from test_runner import WaitPhase

NOW = datetime(2026, 12, 18, 23, 30, 0).astimezone()


@pytest.mark.parametrize(
    ("text", "after"),
    [
        ("90m", timedelta(minutes=90)),
        ("2h30m", timedelta(hours=2, minutes=30)),
        ("1.5h", timedelta(hours=1, minutes=30)),
        ("45s", timedelta(seconds=45)),
        ("1h0m10s", timedelta(hours=1, seconds=10)),
        ("0s", timedelta(0)),
    ],
)
def test_a_time_from_now(text, after):
    assert parse_until(text, NOW) == NOW + after


def test_a_clock_time_is_its_next_occurrence():
    assert parse_until("23:45", NOW) == NOW.replace(minute=45)  # later today
    tomorrow = parse_until("01:55", NOW)  # past midnight: tomorrow
    assert tomorrow == (NOW + timedelta(days=1)).replace(hour=1, minute=55)
    assert parse_until("23:30", NOW) == NOW + timedelta(days=1)  # now itself has passed


def test_a_clock_time_across_the_end_of_summer_time_is_that_days_wall_clock(monkeypatch):
    if not Path("/usr/share/zoneinfo/Europe/Berlin").is_file():
        pytest.skip("no tz database (Debian's tzdata) to take Europe/Berlin from")
    monkeypatch.setenv("TZ", "Europe/Berlin")
    time.tzset()
    try:
        now = datetime(2026, 10, 24, 23, 30).astimezone()  # CEST, +02:00; the clocks go back at 03:00
        at = parse_until("04:00", now)
        assert (at.hour, at.minute, at.utcoffset()) == (4, 0, timedelta(hours=1))  # 04:00 CET, not 03:00
        assert at - now == timedelta(hours=5, minutes=30)
        assert parse_until("2026-10-25T04:00Z", now).hour == 5  # a zone of its own: said in local time
    finally:
        monkeypatch.undo()  # TZ as it was, then the C library told so
        time.tzset()


def test_an_iso_time_in_the_future_and_one_that_has_passed():
    assert parse_until("2026-12-19T01:55", NOW) == datetime(2026, 12, 19, 1, 55).astimezone()
    with pytest.raises(SarError, match="that time has passed"):
        parse_until("2026-12-18T01:55", NOW)


@pytest.mark.parametrize("text", ["soon", "", "25:00", "12:75", "90", "1d", "m", "1000000000h"])
def test_anything_else_is_refused_with_the_forms_it_takes(text):
    with pytest.raises(SarError, match=r"--until") as refused:
        parse_until(text, NOW)
    assert "\n" not in str(refused.value)


def test_a_phase_fits_when_its_time_left_with_the_margin_ends_before_the_deadline():
    clock = {"now": NOW.timestamp()}
    needs = {"short": 600.0, "long": 3100.0, "eval": None}
    deadline = Deadline(NOW + timedelta(hours=1), lambda name: needs[name], lambda: clock["now"])
    assert deadline.fits("short") and deadline.fits("eval") and not deadline.fits("long")  # 1.2 x 3100 > 3600
    assert not deadline.passed()
    clock["now"] += 3600 - 700  # 700 s left: 1.2 x 600 = 720 s no longer fits
    assert not deadline.fits("short") and deadline.fits("eval")
    clock["now"] += 700
    assert deadline.passed()


# ---------------------------------------------------------------- in the scheduler, with real workers
@dataclasses.dataclass(frozen=True)
class TimedPhase(FilePhase):
    """A phase of ``steps`` samples whose estimate (``need_s``) the test sets; writes its key at once."""

    need_s: float = 0.0

    def run(self) -> None:
        self.key.parent.mkdir(parents=True, exist_ok=True)
        self.key.write_text("done")


@dataclasses.dataclass(frozen=True)
class StopPhase(WaitPhase):
    """The runner tests' phase that waits until told to stop (SIGTERM) and says so, with an estimate."""

    need_s: float = 0.0


def test_a_free_core_takes_first_what_finishes_before_the_deadline(tmp_path, capsys):
    from sar.experiments.runner import LocalBackend
    from sar.experiments.scheduler import schedule

    long = TimedPhase(tmp_path / "long" / "out", steps=300_000, need_s=3 * 3600)
    short = TimedPhase(tmp_path / "short" / "out", steps=100_000, need_s=600)
    started = []

    def on_event(event, phase, outcome):
        if event == "start":
            started.append(phase.key)

    deadline = Deadline(datetime.now().astimezone() + timedelta(hours=1), lambda p: p.need_s)
    outcome = schedule(
        [long, short], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False, on_event=on_event,
        deadline=deadline,
    )  # fmt: skip
    assert started == [short.key, long.key]  # without a deadline the longer critical path goes first
    assert {p.key for p in outcome.done} == {long.key, short.key}
    said = capsys.readouterr().err
    assert f"ends after {deadline.text}; nothing that ends before is ready" in said
    assert said.count("ends after") == 1  # said of the long one only
    started.clear()
    for phase in (long, short):
        phase.key.unlink()
    schedule([long, short], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False, on_event=on_event)
    assert started == [long.key, short.key]
    started.clear()
    for phase in (long, short):  # order: file: a later entry's run that fits goes before an earlier's that
        phase.key.unlink()  # does not; among those that fit, the earlier entry's goes first
    other = TimedPhase(tmp_path / "other" / "out", steps=200_000, need_s=900)
    schedule(
        [long, short, other], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False, on_event=on_event,
        deadline=deadline, priority={long.key: 0, short.key: 1, other.key: 2},
    )  # fmt: skip
    assert started == [short.key, other.key, long.key]  # (without priority: other, the longer, first)


def test_at_the_deadline_running_phases_checkpoint_and_the_rest_wait(tmp_path):
    from sar.experiments.runner import LocalBackend
    from sar.experiments.scheduler import read_attempts, schedule

    running = StopPhase(tmp_path / "running" / "out", steps=1000, need_s=60)
    later = TimedPhase(tmp_path / "later" / "out", needs=(running.key,), steps=1000, need_s=60)
    at = datetime.now().astimezone() + timedelta(hours=1)

    def clock() -> float:  # the deadline comes once the first phase has started: an event, not a wait
        return at.timestamp() + (1 if (running.key.parent / "started").is_file() else -3600)

    with pytest.raises(DeadlineReached, match=r"2 phases not finished at .*run the same command again"):
        schedule(
            [running, later], LocalBackend(1), retries=3, poll_s=0.05, show_bar=False,
            deadline=Deadline(at, lambda p: p.need_s, clock),
        )  # fmt: skip
    assert (running.key.parent / "terminated").read_text() == "SIGTERM"
    ends = [r["ending"] for r in read_attempts(running) if r["event"] == "end"]
    assert ends == ["interrupted"]  # stopped, not retried
    assert not later.key.parent.exists()  # never started


class GrowingEstimate:
    """The estimate of a sweep whose speeds are measured again: ``grows``'s time left jumps to 2 h once its
    worker has started (its ``started`` file), as a new machine's first windows showed it half as fast as
    its CPU kind's runs said. Remembers each worker of it seen (their pids)."""

    def __init__(self, grows: StopPhase) -> None:
        self.grows, self.pids = grows, set()

    def seen(self) -> bool:
        started = self.grows.key.parent / "started"
        if started.is_file():
            self.pids.add(started.read_text())
        return started.is_file()

    def __call__(self, phase) -> float:
        return 7200.0 if phase.key == self.grows.key and self.seen() else phase.need_s


def test_a_running_phase_that_will_not_finish_gives_its_slot_to_a_ready_one_that_will(tmp_path, capsys):
    from sar.experiments.runner import LocalBackend
    from sar.experiments.scheduler import read_attempts, schedule

    grows = StopPhase(tmp_path / "grows" / "out", steps=1000, need_s=600)
    short = TimedPhase(tmp_path / "short" / "out", steps=1000, need_s=600)
    estimate = GrowingEstimate(grows)
    at = datetime.now().astimezone() + timedelta(hours=1)
    started = []

    looks = {"n": 0}

    def clock() -> float:  # the deadline comes once ``grows`` has started again after ``short``: events
        looks["n"] += estimate.seen()  # (or after 2,000 looks that saw it: a scheduler that never stops
        again = short.key.is_file() and len(estimate.pids) == 2  # it fails below rather than hangs)
        return at.timestamp() + (1 if again or looks["n"] > 2000 else -3600)

    with pytest.raises(DeadlineReached, match=r"1 phases not finished"):
        schedule(
            [grows, short], LocalBackend(1), retries=0, poll_s=0.05, show_bar=False, recheck_s=0,
            on_event=lambda event, phase, _: started.append(phase.key) if event == "start" else None,
            deadline=Deadline(at, estimate, clock), priority={grows.key: 0, short.key: 1},
        )  # fmt: skip
    assert started == [grows.key, short.key, grows.key]  # both fit at first: the file's order
    assert short.key.read_text() == "done"
    ends = [r["ending"] for r in read_attempts(grows) if r["event"] == "end"]
    assert ends == ["interrupted", "interrupted"]  # for ``short``, then at the deadline; retries=0 held
    said = capsys.readouterr().err
    assert said.count("stop   ") == 1  # once: started again late, it is not stopped for another
    assert f"its slot goes to {short.key}, which ends before" in said
    assert f"start  {grows.key}: " in said and "nothing that ends before is ready)" in said


def test_a_running_phase_keeps_its_slot_when_no_ready_phase_would_finish(tmp_path, capsys):
    from sar.experiments.runner import LocalBackend
    from sar.experiments.scheduler import read_attempts, schedule

    grows = StopPhase(tmp_path / "grows" / "out", steps=1000, need_s=600)
    after = TimedPhase(tmp_path / "after" / "out", needs=(grows.key,), steps=1000, need_s=600)  # not ready
    estimate = GrowingEstimate(grows)
    at = datetime.now().astimezone() + timedelta(hours=1)
    looks = {"n": 0}

    def clock() -> float:  # the deadline comes after many rounds that saw ``grows`` running and late
        looks["n"] += estimate.seen()
        return at.timestamp() + (1 if looks["n"] > 50 else -3600)

    with pytest.raises(DeadlineReached, match=r"2 phases not finished"):
        schedule(
            [grows, after], LocalBackend(1), retries=0, poll_s=0.01, show_bar=False, recheck_s=0,
            deadline=Deadline(at, estimate, clock),
        )  # fmt: skip
    ends = [r["ending"] for r in read_attempts(grows) if r["event"] == "end"]
    assert ends == ["interrupted"]  # at the deadline only
    assert "stop   " not in capsys.readouterr().err
    assert not after.key.parent.exists()


def test_sar_sweep_until_stops_before_starting_and_refuses_a_bad_time(tmp_path):
    example = Path(__file__).parents[1] / "examples" / "sweeps" / "smoke.yaml"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [os.environ.get("PYTHONPATH")]))}

    def sar(*args: str) -> subprocess.CompletedProcess:
        command = [sys.executable, "-m", "sar.cli", "sweep", str(example), "--out", str(tmp_path), *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)

    bad = sar("--until", "soon")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().splitlines() == [
        "sar: error: --until 'soon': give a time from now (90m, 2h30m), a clock time (01:55) or an ISO date "
        "and time (2026-12-19T01:55)"
    ]
    now = sar("--until", "0s")  # already come: nothing starts, the state says what is left
    assert now.returncode == 124, now.stderr
    assert "reached; running phases checkpoint first" in now.stderr
    assert "sar: stopped:" in now.stderr and "run the same command again to resume them" in now.stderr
    assert "start " not in now.stderr
    status = json.loads(next((tmp_path / "sweeps").glob("*/status.json")).read_text())
    assert {p["status"] for p in status["phases"]} == {"pending"}
    assert list(tmp_path.rglob("experiment.json"))  # a stopped sweep still writes its entries' records
    assert "pending" in now.stdout.splitlines()[-1]  # and its table of every phase
    plan = sar("--until", "2h", "--dry-run")
    assert plan.returncode == 0 and "min left) [1 CPU]" in plan.stdout  # each training phase's estimate


def test_the_plan_says_what_would_finish_by_the_deadline(tmp_path):
    from sar.sweep import Sweep, parse_spec

    entry = {"experiment": "reorient", "methods": ["e2e", "sar"], "transfer": False}
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0], "runs": [entry]}, out=tmp_path))
    # 30 updates/s: 120 samples/s at quick's 0.25 updates per sample; x 1.2, play (250k) 2,500 s, SAR-RL
    # (300k) 3,000 s after it, RL-E2E (550k) 5,500 s
    measured = ({"": [30.0]}, "assumed")
    now = datetime.now().astimezone()
    line = sweep.forecast(2, now + timedelta(hours=2), measured)
    finish, stop = line.split("training runs to finish: ")[1].split("; to start and stop there: ")
    assert {f.strip() for f in finish.split(",")} == {
        "reorient/quick/seed0/play", "reorient/quick/seed0/e2e", "reorient/quick/seed0/sar"
    }  # fmt: skip
    assert stop.startswith("none")
    line = sweep.forecast(2, now + timedelta(hours=1.5), measured)  # RL-E2E and SAR-RL no longer fit
    finish, stop = line.split("training runs to finish: ")[1].split("; to start and stop there: ")
    assert finish == "reorient/quick/seed0/play"
    assert stop.split(" (")[0].split(", ") == ["reorient/quick/seed0/e2e", "reorient/quick/seed0/sar"]
    line = sweep.forecast(1, now + timedelta(hours=1), measured)  # one slot: play, then the longer chain
    assert "finish: reorient/quick/seed0/play; to start and stop there: reorient/quick/seed0/e2e (" in line
    plan = sweep.describe(2, now + timedelta(hours=2))
    assert any(line.startswith("  by ") and "2 at once" in line for line in plan)
