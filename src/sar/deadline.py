"""A time to stop by (``sar sweep --until``): the end of a working session, or of a cluster job's walltime.

At that time a sweep stops as on SIGINT (running phases checkpoint; the same command resumes them). Before
it, a free core takes first a phase that its measured speed says will finish in time, so that a sitting
ends with finished, exportable runs rather than several half-done ones; a phase that will not finish still
starts when nothing that would is ready (a core left idle gains nothing, and its checkpoint carries over
where the results folder survives). A sweep's ``order: file`` orders the phases that fit, and those that
do not: an earlier entry's run that cannot finish gains nothing from going before a later one's that can.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timedelta
from datetime import time as dtime
from typing import Any

from sar.errors import RunInterrupted, SarError

FIT_MARGIN = 1.2
"""A phase fits when ``FIT_MARGIN`` times its estimated time left ends before the deadline: the estimate is a
run's speed on a core of its own (:func:`sar.sweep._measured_sps`), and a core shared with other work, a
checkpoint or an evaluation during training makes the real time longer."""

_DURATION = re.compile(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)m)?(?:(\d+(?:\.\d+)?)s)?")
_CLOCK = re.compile(r"(\d{1,2}):(\d{2})")


class DeadlineReached(RunInterrupted):
    """A sweep stopped at its ``--until`` time with phases left, which checkpointed (exit code 124, as
    timeout(1)): the same command resumes them."""


@dataclass(frozen=True)
class Deadline:
    """When to stop, and how long each phase still needs (seconds, or None when unknown)."""

    at: datetime
    seconds_left: Callable[[Any], float | None] = lambda phase: None
    clock: Callable[[], float] = time.time
    """Seconds since the epoch; a test moves it on an event instead of waiting for the time."""

    @property
    def text(self) -> str:
        return clock_text(self.at)

    def passed(self) -> bool:
        return self.clock() >= self.at.timestamp()

    def fits(self, phase: Any) -> bool:
        """Whether ``phase`` is expected to finish before the deadline (one with no estimate does: an
        evaluation, a synergy fit)."""
        need = self.seconds_left(phase)
        return need is None or self.clock() + FIT_MARGIN * need <= self.at.timestamp()

    def ends_after(self, phase: Any) -> bool:
        """Whether ``phase`` is expected to end after the deadline even at full speed (its estimate without
        :data:`FIT_MARGIN`): a running phase :func:`sar.experiments.scheduler.schedule` stops to give its
        core to one that fits (one with no estimate never does)."""
        need = self.seconds_left(phase)
        return need is not None and self.clock() + need > self.at.timestamp()


def parse_until(text: str, now: datetime | None = None) -> datetime:
    """The time ``text`` names, as a local, timezone-aware datetime: a time from now (``90m``, ``2h30m``,
    ``1.5h``, ``45s``), a clock time (``01:55``: its next occurrence, today or tomorrow) or an ISO date and
    time (``2026-12-19T01:55``; local time unless it names a zone).

    Raises:
        SarError: none of these, or an ISO time already past.
    """
    now = (now or datetime.now()).astimezone()
    text = text.strip()
    duration = _DURATION.fullmatch(text)
    if text and duration and any(duration.groups()):
        hours, minutes, seconds = (float(g) if g else 0.0 for g in duration.groups())
        try:
            return (now + timedelta(hours=hours, minutes=minutes, seconds=seconds)).astimezone()
        except OverflowError:
            raise SarError(f"--until {text}: too far ahead; give a time within a few years") from None
    clock = _CLOCK.fullmatch(text)
    if clock:
        hour, minute = int(clock[1]), int(clock[2])
        if hour > 23 or minute > 59:
            raise SarError(f"--until {text}: not a clock time; give HH:MM from 00:00 to 23:59")
        # as a local wall-clock time, then placed in time: across a change to or from summer time the
        # offset is that of the day it falls on, not today's
        wall = datetime.combine(now.replace(tzinfo=None).date(), dtime(hour, minute))
        at = wall.astimezone()
        return at if at > now else (wall + timedelta(days=1)).astimezone()
    try:
        at = datetime.fromisoformat(text)
    except ValueError:
        raise SarError(
            f"--until {text!r}: give a time from now (90m, 2h30m), a clock time (01:55) or an ISO date and "
            "time (2026-12-19T01:55)"
        ) from None
    at = at.astimezone()  # a naive time is local; one with a zone is said in local time
    if at <= now:
        raise SarError(f"--until {text}: that time has passed (it is {now:%Y-%m-%d %H:%M} now)")
    return at


def clock_text(at: datetime) -> str:
    """``at`` as a sweep's lines say it: ``01:55 UTC`` (with the date when it is not today), local time."""
    at, now = at.astimezone(), datetime.now().astimezone()
    day = "" if at.date() == now.date() else f"{at:%Y-%m-%d} "
    return f"{day}{at:%H:%M} {at.tzname() or ''}".rstrip()
