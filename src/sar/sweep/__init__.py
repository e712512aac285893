"""``sar sweep``: many experiments, methods, seeds and ablation values as one plan, on this machine or on a
Ray cluster, resumable and tolerant of workers that die (docs/sweeps.md).

The sweep keeps no state of its own beyond what its phases write: a phase is done when its output exists
(:mod:`sar.experiments.phases`), so a re-invoked sweep skips it. ``OUT/sweeps/<name>/`` holds the spec as
run, ``status.json`` (each phase's status, attempts and folder) and a lock against a second driver.
"""

from __future__ import annotations

import fcntl
import functools
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from tqdm.auto import tqdm

from sar.deadline import Deadline
from sar.errors import RunBusy, RunInterrupted, SarError
from sar.experiments.phases import Phase, TrainPhase
from sar.experiments.scheduler import (
    Outcome,
    cannot_start,
    cannot_start_line,
    critical_path_order,
    fit_order,
    read_attempts,
    schedule,
)
from sar.files import read_table
from sar.mirror import Mirror
from sar.provenance import cpu_kind, machine, read_sessions, same_boot, same_kind
from sar.rundir import checkpoint_step, exported
from sar.sweep.spec import (
    Resources,
    RunSpec,
    SpecError,
    SweepSpec,
    expand,
    load_spec,
    parse_grid,
    parse_spec,
    prefer_text,
)

__all__ = ["SpecError", "Sweep", "SweepSpec", "load_spec", "parse_grid", "parse_spec"]


class FolderLeft(NamedTuple):
    """The training an experiment folder still needs (:meth:`Sweep.left_by_folder`), its held runs apart."""

    folder: str
    runs: int
    hours: float
    held_runs: int
    held_hours: float

    def text(self) -> str:
        """As the dry run says it: ``reorient/fast 11.4 core-hours (12 runs, held)``, or with some held
        ``locomotion/medium 52.5 core-hours (16 runs, 12 of them held: 32.3 core-hours)``."""
        runs = _plural(self.runs, "run", "runs")
        if self.held_runs == self.runs:
            runs += ", held"
        elif self.held_runs:
            runs += f", {self.held_runs} of them held: {self.held_hours:.1f} core-hours"
        return f"{self.folder} {self.hours:.1f} core-hours ({runs})"


ASSUMED_UPDATES_PER_S = 30.0
"""Gradient updates per second of one training run on one core, before any run of the sweep has measured
its speed. The update is most of a sample's cost (docs/performance.md), so samples/s scale as 1 / updates
per sample: on this project's 2-core machines the quick agent (0.25 updates per sample) ran ~120
samples/s on the hand and the legs, the paper's (one per sample) ~29."""
MIN_UPDATES_PER_SAMPLE = 0.05
"""Below this the env's step, not the update, bounds the speed: the scaling stops here."""


def _updates_per_sample(phase: TrainPhase) -> float:
    return max(phase.config.agent.updates_per_step, MIN_UPDATES_PER_SAMPLE)


UNSHARED_QUANTILE = 0.9
"""Which of a run's measured speeds counts as its speed on a core of its own (:func:`_measured_sps`)."""
WINDOW_SAMPLES = 5_000
"""Samples per window over which a speed is measured (a metrics row comes every ~1,000 samples)."""


def _clock_points(phase: TrainPhase) -> list[tuple[float, float]]:
    """The run's (step, ``time/train_s``) metrics rows after ``learning_starts`` (random warm-up samples
    cost no update), read once for :func:`_measured_sps`."""
    points = []
    for row in read_table(Path(phase.run_dir) / "metrics.csv"):
        try:
            step, seconds = float(row["step"]), float(row["time/train_s"])
        except (KeyError, ValueError):  # a table without the clock column: nothing to measure
            continue
        if step >= phase.config.agent.learning_starts:
            points.append((step, seconds))
    return points


def _measured_sps(
    points: list[tuple[float, float]], since_step: float = 0.0, windows_only: bool = False
) -> float | None:
    """The run's samples/s with a core to itself, from its :func:`_clock_points`: the 90th percentile of
    its speeds over windows of :data:`WINDOW_SAMPLES` samples, each from two metrics rows (samples over
    ``time/train_s`` between them). The stretches it shared its core with another job, tests or CI, or
    was starved by a busier process, thus do not count as its speed.
    ``train/sps`` itself is the mean since the process started, which carries a starved stretch into every
    later row; the last row alone, as before, gave 2.5 samples/s for a run stopped while starved, against
    ~60 on a core of its own. A run with less than one window: its mean speed after warm-up. None before
    two such rows. ``since_step``: only the rows from that step on (the sessions of one machine,
    :func:`_this_machine_since`); ``windows_only``: None rather than the mean of less than one window."""
    points = [point for point in points if point[0] >= since_step]
    speeds = []
    if points:
        start = points[0]
        for step, seconds in points[1:]:
            if step < start[0] or seconds < start[1]:  # records dropped on a resume: a new window
                start = (step, seconds)
            elif step - start[0] >= WINDOW_SAMPLES and seconds > start[1]:
                speeds.append((step - start[0]) / (seconds - start[1]))
                start = (step, seconds)
    if (
        not speeds
        and not windows_only
        and len(points) >= 2
        and points[-1][1] > points[0][1]
        and points[-1][0] > points[0][0]
    ):
        speeds = [(points[-1][0] - points[0][0]) / (points[-1][1] - points[0][1])]
    if not speeds:
        return None
    speeds.sort()
    return speeds[min(len(speeds) - 1, int(UNSHARED_QUANTILE * len(speeds)))]


def _by_key(runs: list[tuple[TrainPhase, float]]) -> dict[str, list[float]]:
    """Updates per second by env, by env and learner (:func:`_learner_key`), by learner (``_cost_key``)."""
    measured: dict[str, list[float]] = {}
    for phase, ups in runs:
        for key in (phase.config.env_id, _learner_key(phase), _cost_key(phase)):
            measured.setdefault(key, []).append(ups)
    return measured


def _this_machine_since(sessions: list[dict[str, Any]], this: dict[str, Any]) -> int | None:
    """The step from which a run's sessions all ran on this machine since its boot (the last ones, from
    the first of them; :func:`sar.provenance.same_boot`), or None when its last session ran elsewhere."""
    since = None
    for session in reversed(sessions):
        if not same_boot(session.get("machine", {}), this):
            break
        since = int(session.get("from_step", 0))
    return since


Speeds = tuple[dict[str, list[float]], str]
"""Updates per second by env, by env and learner (``_learner_key``), by learner (``_cost_key``) and in all
(``""``), and where they came from (:meth:`Sweep.speeds`)."""


@dataclass
class Sweep:
    """A checked spec and its phases, ready to print or run."""

    spec: SweepSpec
    phases: list[Phase]
    resources: dict[Any, Resources]
    owner: dict[Any, RunSpec]
    held: dict[Any, str]
    """Phases that only entries with a ``hold`` plan, with its reason: never started (:attr:`runnable`)."""

    @classmethod
    def of(cls, spec: SweepSpec) -> Sweep:
        return cls(spec, *expand(spec))

    @property
    def runnable(self) -> list[Phase]:
        """The phases a sweep runs: all but the held ones."""
        return [p for p in self.phases if p.key not in self.held]

    def label(self, phase: Phase) -> str:
        try:
            return str(Path(phase.key).relative_to(self.spec.out))
        except ValueError:
            return str(phase.key)

    def folder(self, phase: Phase) -> str:
        """Its experiment folder, ``recipe/preset``: the first two parts of its label."""
        return "/".join(Path(self.label(phase)).parts[:2])

    def held_left(self) -> list[Phase]:
        """The held phases not done yet, in plan order."""
        return [p for p in self.phases if p.key in self.held and not p.done()]

    def state(self, phase: Phase) -> str:
        if phase.done():
            return "done"
        if phase.key in self.held:
            return "held"
        started = isinstance(phase, TrainPhase) and checkpoint_step(phase.run_dir) is not None
        return "resume" if started else "todo"

    def priority(self) -> dict[Any, int] | None:
        """For ``order: file``: each phase's rank, the index of the first entry that planned it."""
        if self.spec.order != "file":
            return None
        index = {id(run): i for i, run in enumerate(self.spec.runs)}
        return {key: index[id(run)] for key, run in self.owner.items()}

    def speeds(self) -> Speeds:
        """The updates per second of its runs, by env, and where they came from: the speed measured by this
        sweep's own runs on a core of their own (:func:`_measured_sps`), as updates per second, so that a
        run's speed carries over to a preset with other updates per sample (``paper``'s one against
        ``quick``'s 0.25). Runs whose every session (``sessions.jsonl``, :mod:`sar.provenance`) ran on this
        machine's kind of CPU (:func:`sar.provenance.same_kind`: model, features, family) are preferred when
        there are any: a campaign resumed on a new machine has runs of the old one, whose speed can be half
        or twice this one's. Above those, key by key: the speeds of the samples made on this very machine
        since its boot (:func:`_this_machine_since`; whole windows only, so a run resumed minutes ago does
        not count), which a sweep restarted on the machine of its last sitting has: two machines of one CPU
        kind ran this project's updates at 96 and 35.8 ms (docs/sweeps.md). Key by key, so that a CrossQ run
        resumed on this machine does not set the speed of SAC runs measured on another of its kind. On Ray,
        this machine is the driver's: other nodes' sessions match its kind at most. Also by env and learner
        (:func:`_learner_key`), which an estimate takes first, and by learner on any env (:func:`_cost_key`).
        Under the key ``""``: all of them."""
        this = machine()
        here = cpu_kind(this)
        runs: list[tuple[TrainPhase, float]] = []  # updates per second of each measured run
        runs_here: list[tuple[TrainPhase, float]] = []
        runs_this_boot: list[tuple[TrainPhase, float]] = []
        for phase in self.phases:
            if isinstance(phase, TrainPhase):
                points = _clock_points(phase)  # one read of its metrics table for both speeds below
                sps = _measured_sps(points)
                if sps:
                    runs.append((phase, sps * _updates_per_sample(phase)))
                    sessions = read_sessions(phase.run_dir)
                    if sessions and all(same_kind(s.get("machine", {}), this) for s in sessions):
                        runs_here.append(runs[-1])
                    since = _this_machine_since(sessions, this)
                    if since is not None and (now := _measured_sps(points, since, windows_only=True)):
                        runs_this_boot.append((phase, now * _updates_per_sample(phase)))
        elsewhere = len(runs)
        if runs_here:
            runs = runs_here
        measured = _by_key(runs)
        measured.update(_by_key(runs_this_boot))  # this machine's own, where it has measured the key
        everything = [ups for _, ups in runs]
        if runs_here:
            source = (
                f"speeds on a core of their own, measured by {len(everything)} of its runs on this CPU "
                f"({here})"
            )
        elif everything:
            source = (
                f"speeds on a core of their own, measured by {elsewhere} of its runs, none recorded on this "
                f"CPU ({here}): a machine of another speed makes this off"
            )
        else:
            source = f"assumed {ASSUMED_UPDATES_PER_S:g} updates/s per core"
        if runs_this_boot:
            source += (
                f"; first, for their env and learner, those of {_plural(len(runs_this_boot), 'run', 'runs')}"
                " on this machine since its boot"
            )
        return {**measured, "": everything or [ASSUMED_UPDATES_PER_S]}, source

    @staticmethod
    def seconds_left(phase: Phase, speeds: dict[str, list[float]]) -> float | None:
        """Training seconds ``phase`` still needs on a core of its own at ``speeds`` (:meth:`speeds`); None
        for a phase that trains nothing (evaluations, recordings and fits are not estimated)."""
        if not isinstance(phase, TrainPhase):
            return None
        return max(0, phase.steps - phase.steps_done()) * _seconds_per_sample(phase, speeds)  # 0 when done

    def left_by_folder(self, measured: Speeds | None = None) -> list[FolderLeft]:
        """What each experiment folder (``recipe/preset``, the first two parts of a label) with training left
        still costs, held runs apart, in plan order (evidence.yaml's items are folders of their own)."""
        speeds = (measured or self.speeds())[0]
        left: dict[str, list[float]] = {}  # folder: [runs, seconds, held runs, held seconds]
        for phase in self.phases:
            if isinstance(phase, TrainPhase) and not phase.done():
                seconds = self.seconds_left(phase, speeds) or 0.0
                row = left.setdefault(self.folder(phase), [0, 0.0, 0, 0.0])
                row[0], row[1] = row[0] + 1, row[1] + seconds
                if phase.key in self.held:
                    row[2], row[3] = row[2] + 1, row[3] + seconds
        return [FolderLeft(f, int(n), s / 3600, int(hn), hs / 3600) for f, (n, s, hn, hs) in left.items()]

    def to_train_again(self) -> list[TrainPhase]:
        """The finished training runs whose weights are gone (:func:`sar.rundir.exported`: a results folder
        rebuilt from exported files) that an unfinished phase needs, in plan order: the plan names what to
        delete to train each again (``cannot start``), and :meth:`estimate` counts none of their samples,
        their done.json saying they are finished. The dry run says their cost apart (:meth:`describe`)."""
        by_key = {p.key: p for p in self.phases}
        again: dict[Any, TrainPhase] = {}
        for phase in self.phases:
            if phase.done() or cannot_start(phase) is None:
                continue
            for need in phase.needs:
                run = by_key.get(need)
                if isinstance(run, TrainPhase) and exported(run.run_dir):
                    again[run.key] = run
        order = {p.key: i for i, p in enumerate(self.phases)}
        return sorted(again.values(), key=lambda p: order[p.key])

    def made_from(self, runs: list[TrainPhase]) -> list[tuple[Phase, list[Phase]]]:
        """The finished phases made from the weights of ``runs`` (:meth:`to_train_again`), each with the
        phases made from it in turn that have started (a checkpoint, or finished): a run trained again is
        another policy (two trainings of one config and seed on one CPU kind in bf16 parted within 25,000
        samples, docs/results.md), so a synergy fit of its old weights then no longer comes from the play
        policy RL+Curr continues. The dry run names them (:meth:`describe`); nothing is deleted here."""
        keys = {r.key for r in runs}
        made = [p for p in self.phases if p.done() and keys & set(p.needs)]
        started = [q for q in self.phases if self.state(q) in ("done", "resume")]
        return [(p, [q for q in started if p.key in q.needs]) for p in made]

    def estimate(self, measured: Speeds | None = None) -> tuple[float, int, str]:
        """Core-hours of training left (:meth:`seconds_left` at :meth:`speeds`, or at ``measured``, what it
        returned), samples left, and where the speed came from. Evaluations, recordings and fits are not
        counted: on a shared core the wall-clock is longer than these hours."""
        speeds, source = measured or self.speeds()
        seconds, left = 0.0, 0
        for phase in self.phases:
            if isinstance(phase, TrainPhase) and not phase.done():
                rest = max(0, phase.steps - phase.steps_done())  # one read of its table
                seconds += rest * _seconds_per_sample(phase, speeds)
                left += rest
        return seconds / 3600, left, source

    def deadline(
        self,
        at: datetime,
        speeds: dict[str, list[float]] | None = None,
        clock: Callable[[], float] = time.time,
    ) -> Deadline:
        """A :class:`sar.deadline.Deadline` at ``at`` whose estimates use ``speeds``, on ``clock``. Without
        ``speeds`` (a sitting's ``--until``): those measured now, measured again when a free core chooses
        and they are :data:`SPEEDS_REFRESH_S` old, so that the windows its runs make on this machine
        (:meth:`speeds`, this machine's first) set the later choices: a new machine's first choices have its
        CPU kind's speeds only, and two machines of one kind have differed 2.7x."""
        if speeds is not None:
            return Deadline(at, functools.partial(self.seconds_left, speeds=speeds), clock)
        live = _LiveSpeeds(self, clock)
        return Deadline(at, lambda phase: self.seconds_left(phase, live()), clock)

    def forecast(self, jobs: int, at: datetime, measured: Speeds | None = None) -> str:
        """What a local run with ``jobs`` slots would finish by ``at``, by replaying the scheduler's choices
        (:func:`sar.experiments.scheduler.schedule` with a deadline) on the estimated training times: one
        line for the plan. Evaluations, recordings and fits count as instant, and every estimate is the
        deadline's, with its margin (:data:`sar.deadline.FIT_MARGIN`): the line errs on the side of less."""
        from sar.deadline import FIT_MARGIN

        speeds = (measured or self.speeds())[0]
        clock = {"t": datetime.now().astimezone().timestamp()}
        deadline = self.deadline(at, speeds, lambda: clock["t"])
        keys = {p.key for p in self.phases}
        finished = {p.key for p in self.phases if p.done()}
        pending = critical_path_order([p for p in self.runnable if p.key not in finished], self.priority())
        running: list[tuple[float, Any]] = []  # (end, phase)
        finishing: list[Any] = []
        stopped: list[Any] = []
        while pending or running:
            ready = [
                p
                for p in pending
                if all(n in finished for n in p.needs if n in keys) and cannot_start(p) is None
            ]
            ready = fit_order(ready, deadline)[0]
            while ready and len(running) < jobs:
                phase = ready.pop(0)
                pending.remove(phase)
                need = FIT_MARGIN * (self.seconds_left(phase, speeds) or 0.0)
                running.append((clock["t"] + need, phase))
            if not running:
                break  # what is left waits on something that cannot run
            running.sort(key=lambda r: r[0])
            end, phase = running.pop(0)
            if end > at.timestamp():
                stopped.extend(p for _, p in [(end, phase), *running] if p.steps > 0)
                break
            clock["t"] = end
            finished.add(phase.key)
            if phase.steps > 0:
                finishing.append(phase)

        def names(phases: list[Any]) -> str:
            return ", ".join(self.label(p) for p in phases) or "none"

        return (
            f"  by {deadline.text} at these speeds, {jobs} at once: training runs to finish: "
            f"{names(finishing)}; to start and stop there: {names(stopped)} (evaluations and fits counted "
            f"as instant, each run's time x {FIT_MARGIN:g})"
        )

    def default_jobs(self) -> int:
        """Local runs at once: this machine's CPUs over the CPUs one training run asks for."""
        per = max(r.cpus for r in self.resources.values())
        return max(1, int(len(os.sched_getaffinity(0)) // per))

    def describe(self, jobs: int | None = None, until: datetime | None = None) -> list[str]:
        """The plan, one line per phase: state, folder, what it does, what it waits for; with ``until``, a
        line on what would finish by then with ``jobs`` slots (:meth:`forecast`)."""
        train = [p for p in self.phases if isinstance(p, TrainPhase)]
        done = sum(p.done() for p in self.phases)
        entries = _plural(len(self.spec.runs), "entry", "entries")
        lines = [
            f"sweep {self.spec.name}: {entries}, {len(self.phases)} phases "
            f"({len(train)} training runs, {sum(p.steps for p in train):,} samples) under {self.spec.out}; "
            f"{done} done"
        ]
        measured = self.speeds()  # reads every run's tables: once
        hours, left, source = self.estimate(measured)
        folders = self.left_by_folder(measured)
        held_hours = sum(f.held_hours for f in folders)
        of_them = f", {held_hours:.1f} of them held" if any(f.held_runs for f in folders) else ""
        lines.append(f"  left: {left:,} training samples, about {hours:.1f} core-hours{of_them} ({source})")
        if len(folders) > 1:
            lines.append("  left by folder: " + ", ".join(f.text() for f in folders))
        speeds = measured[0]
        if again := self.to_train_again():
            costs = [p.steps * _seconds_per_sample(p, speeds) / 3600 for p in again]
            runs = ", ".join(f"{self.label(p)} {h:.1f}" for p, h in zip(again, costs, strict=True))
            lines.append(
                f"  to train again, not in the hours above: about {sum(costs):.1f} core-hours "
                f"({runs}): finished, but their weights are gone and unfinished phases need them "
                "(below: cannot start)"
            )
            for made, started in self.made_from(again):
                fix = (
                    f"keep it: {', '.join(map(self.label, started))} started from it"
                    if started
                    else f"nothing has started from it: delete {made.key} to make it again from the run "
                    "trained again, so that every method of its seed continues one play run"
                )
                lines.append(
                    f"  made from the old weights of a run to train again (a run trained again is another "
                    f"policy): {self.label(made)} ({fix})"
                )
        waiting = [self.held[p.key] for p in self.held_left()]
        for why in dict.fromkeys(waiting):  # one line per reason, in plan order
            count = _plural(waiting.count(why), "phase", "phases")
            lines.append(f"  held, never started by a sweep ({count}): {why}")
        if until is not None:
            lines.append(self.forecast(jobs or self.default_jobs(), until, measured))
        for phase in self.phases:
            res = self.resources[phase.key]
            needs = [self.label(_Key(n)) for n in phase.needs]
            after = f"; after {', '.join(needs)}" if needs else ""
            ask = f"{res.cpus:g} CPU" + (f", {res.gpus:g} GPU" if res.gpus else "")
            if res.prefer:
                ask += f", on Ray preferring {prefer_text(res.prefer)}"
            seconds = self.seconds_left(phase, speeds)  # 0 when done: no estimate shown
            eta = f" (~{_duration_text(seconds)} left)" if seconds else ""
            lines.append(
                f"  [{self.state(phase):6s}] {self.label(phase)}: {phase.describe()}{eta} [{ask}]{after}"
            )
            if note := cannot_start_line(phase):
                lines.append(note)
        return lines

    def status(self, phase: Phase, outcome: Outcome | None) -> str:
        """A phase's status for the table and status.json: the invocation's, or held, done, pending."""
        if phase.key in self.held and not phase.done():
            return "held"
        if outcome:
            return outcome.status(phase)
        return "already done" if phase.done() else "pending"

    def table(self, outcome: Outcome | None) -> list[str]:
        """Each phase's status, attempts in this invocation, and where its results (or its log) are."""
        rows = [("status", "tries", "phase", "results")]
        for phase in self.phases:
            status = self.status(phase, outcome)
            tries = str(outcome.tries.get(phase.key, 0)) if outcome else "0"
            attempted = bool(outcome and outcome.tries.get(phase.key))  # one refused up front was not
            where = str(phase.log_path) if status == "FAILED" and attempted else str(phase.key)
            rows.append((status, tries, self.label(phase), where))
        widths = [max(len(r[i]) for r in rows) for i in range(3)]
        return ["  ".join(c.ljust(w) for c, w in zip(r[:3], widths, strict=True)) + "  " + r[3] for r in rows]

    def write_status(self, outcome: Outcome | None, backend: str) -> Path:
        from datetime import UTC, datetime

        from sar.files import write_json_atomically

        phases = []
        for phase in self.phases:
            phases.append(
                {
                    "phase": self.label(phase),
                    "status": self.status(phase, outcome),
                    "tries": outcome.tries.get(phase.key, 0) if outcome else 0,
                    "attempts": len([a for a in read_attempts(phase) if a.get("event") == "start"]),
                    "detail": outcome.details.get(phase.key, "") if outcome else "",
                    "path": str(phase.key),
                }
            )
        data = {
            "name": self.spec.name,
            "backend": backend,
            "at": datetime.now(UTC).isoformat(),
            "phases": phases,
        }
        return write_json_atomically(self.spec.state_dir / "status.json", data, indent=1)

    def write_summaries(self, command: str) -> list[Path]:
        """Each entry's results table (as ``sar run`` writes it) and its ``experiment.json`` record."""
        from datetime import UTC, datetime

        from sar.report.summary import record_experiment, summarize, summary_path, write_csv

        groups: dict[Path, list[RunSpec]] = {}  # entries that share one table are summarized together
        for run in self.spec.runs:
            root = self.spec.out / run.recipe / run.preset
            groups.setdefault(summary_path(root, run.experiment, run.recipe), []).append(run)
        at = datetime.now(UTC).isoformat()  # one invocation, however many tables share its folder
        order = ("sar", "e2e", "curr")  # the paper's order, whatever order the file's entries give
        for path, runs in groups.items():
            first = runs[0]
            named = dict.fromkeys(m for r in runs for m in r.methods)
            methods = ",".join(sorted(named, key=lambda m: order.index(m) if m in order else len(order)))
            seeds = sorted({s for r in runs for s in r.seeds})
            record_experiment(
                path.parent, first.experiment, first.recipe, first.preset, methods or "sar", seeds, command,
                at=at,
            )  # fmt: skip
            phases = {p.key: p for r in runs for p in r.phases(self.spec.out)}
            write_csv(summarize(list(phases.values())), path)
        return list(groups)


def _cost_key(phase: TrainPhase) -> str:
    """What sets an update's cost, on any env: the learner, its widths, batch, critics, actor delay and
    precision. Updates per second do not carry over between learners: CrossQ at a quarter of its widths
    costs 1.3x SAC's update on the hand (docs/performance.md, "Learners"); estimated at the SAC runs'
    speed, a ``fast`` run of 300k samples was given 22 min on a core of its own, its learner's runs say
    28 (docs/sweeps.md)."""
    a = phase.config.agent
    cost = (a.algo, a.net_arch, a.critic_arch, a.batch_size, a.n_critics, a.policy_delay, a.precision)
    return "learner " + " ".join(str(x) for x in cost)


def _learner_key(phase: TrainPhase) -> str:
    """Its env and its learner (:func:`_cost_key`)."""
    return f"{phase.config.env_id} {_cost_key(phase)}"


def _seconds_per_sample(phase: TrainPhase, speeds: dict[str, list[float]]) -> float:
    """A training sample's seconds on a core of its own at ``speeds``: its env's runs with its learner
    (:func:`_learner_key`), else its env's, else its learner's on any env (the legs' terrains before any
    of their runs), else all of them."""
    keys = (_learner_key(phase), phase.config.env_id, _cost_key(phase))
    ups = next((speeds[k] for k in keys if speeds.get(k)), speeds[""])
    return _updates_per_sample(phase) / (sum(ups) / len(ups))


def _duration_text(seconds: float) -> str:
    """``1 h 05 min`` / ``42 min``: a phase's estimated training time left, as the plan prints it."""
    minutes = max(1, round(seconds / 60))
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"


def _plural(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


SPEEDS_REFRESH_S = 600.0
"""Seconds after which a sitting's deadline measures its sweep's speeds again (:meth:`Sweep.deadline`): a
window of :data:`WINDOW_SAMPLES` takes a few minutes, and measuring reads every run's metrics table."""


@dataclass
class _LiveSpeeds:
    """A sweep's speeds (:meth:`Sweep.speeds`), measured again when asked once they are
    :data:`SPEEDS_REFRESH_S` old on ``clock``."""

    sweep: Sweep
    clock: Callable[[], float]
    measured_at: float | None = None
    speeds: dict[str, list[float]] | None = None

    def __call__(self) -> dict[str, list[float]]:
        now = self.clock()
        if self.speeds is None or self.measured_at is None or now - self.measured_at >= SPEEDS_REFRESH_S:
            self.speeds, self.measured_at = self.sweep.speeds()[0], now
        return self.speeds


@dataclass(frozen=True)
class _Key:
    """A path as a phase-like object, for :meth:`Sweep.label`."""

    key: Path


@contextmanager
def _sweep_lock(spec: SweepSpec) -> Iterator[None]:
    spec.state_dir.mkdir(parents=True, exist_ok=True)
    with open(spec.state_dir / ".lock", "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunBusy(
                f"another `sar sweep {spec.name}` is running on {spec.out}; wait for it or stop it"
            ) from None
        yield


def run_sweep(
    sweep: Sweep,
    *,
    backend: str,
    address: str | None,
    jobs: int | None,
    command: str,
    echo: Callable[[str], None],
    poll_s: float = 1.0,
    until: datetime | None = None,
    mirror: Mirror | None = None,
) -> Outcome | None:
    """Run what is not done and write status.json; returns None (and writes nothing) when everything
    already was. On Ray the results root must be absolute (workers have other working directories).
    ``until``: stop then, and before it start first what is expected to finish (:mod:`sar.deadline`).
    ``mirror``: copy the finished phases' small files there at the start, as each phase finishes and at
    the end or stop (:mod:`sar.mirror`).

    Raises:
        RunInterrupted: SIGINT / SIGTERM; the running phases checkpointed (the next invocation resumes).
        DeadlineReached: ``until`` came with phases left; the same (the next invocation resumes).
    """
    spec = sweep.spec
    if backend == "ray" and not spec.out.is_absolute():
        raise SarError(f"out {spec.out}: give an absolute path on a file system every node mounts")
    keep = _keeping(mirror, spec.name)
    if all(p.done() for p in sweep.runnable):
        if held := len(sweep.held_left()):
            echo(
                f"sweep {spec.name}: every phase not held is done; {_plural(held, 'phase', 'phases')} held "
                "(the hold of their entries in the sweep file says why); nothing to run"
            )
        else:
            echo(f"sweep {spec.name}: all {len(sweep.phases)} phases are already done; nothing to run")
        for line in sweep.table(None):
            echo(line)
        keep()
        return None
    with _sweep_lock(spec):
        if mirror is not None:
            copied = keep()
            echo(
                f"sweep {spec.name}: mirrors finished phases to {', '.join(str(d) for _, d in mirror.pairs)}"
                f" ({copied} files copied now)"
            )
        (spec.state_dir / "spec.yaml").write_text(yaml.safe_dump(spec.to_dict(), sort_keys=False))
        deadline = sweep.deadline(until) if until is not None else None
        if deadline is not None:
            echo(
                f"sweep {spec.name}: stops at {deadline.text} (running phases checkpoint); until then a free "
                "core takes first what is expected to finish by then"
            )
        try:
            if backend == "ray":
                outcome = _on_ray(sweep, address, poll_s, echo, deadline, keep)
            else:
                from sar.experiments.runner import LocalBackend

                jobs = jobs or sweep.default_jobs()
                echo(f"sweep {spec.name}: local backend, {jobs} at once")
                outcome = _scheduled(sweep, LocalBackend(jobs), poll_s, backend, deadline, keep)
        except RunInterrupted as stopped:  # a stop (Ctrl-C, --until) is a sitting's end: what finished is
            sweep.write_summaries(command)  # in the tables, and the table says what did
            keep()
            if (done := getattr(stopped, "outcome", None)) is not None:
                for line in sweep.table(done):
                    echo(line)
            raise
        sweep.write_summaries(command)
        keep()
        status = sweep.write_status(outcome, backend)
    for line in sweep.table(outcome):
        echo(line)
    echo(
        f"sweep {spec.name}: {len(outcome.done)} phases done now, {len(outcome.skipped)} already done, "
        f"{len(outcome.failed)} failed, {len(outcome.blocked)} blocked; status in {status}"
    )
    return outcome


def _keeping(mirror: Mirror | None, name: str) -> Callable[[], int]:
    """A call that updates ``mirror`` (nothing without one), its warnings beside the progress line."""

    def keep() -> int:
        if mirror is None:
            return 0
        return mirror.update(lambda line: tqdm.write(f"sweep {name}: {line}", file=sys.stderr))

    return keep


def _scheduled(
    sweep: Sweep,
    backend: Any,
    poll_s: float,
    name: str,
    deadline: Deadline | None,
    keep: Callable[[], int],
) -> Outcome:
    def on_event(event: str, _phase: Phase, _outcome: Outcome) -> None:
        if event == "done":
            keep()

    try:
        return schedule(
            sweep.runnable,
            backend,
            desc=f"sweep {sweep.spec.name}",
            label=sweep.label,
            retries=sweep.spec.retries,
            poll_s=poll_s,
            on_event=on_event,
            priority=sweep.priority(),
            deadline=deadline,
        )
    except RunInterrupted as stopped:
        sweep.write_status(getattr(stopped, "outcome", None), name)
        raise


def _on_ray(
    sweep: Sweep,
    address: str | None,
    poll_s: float,
    echo: Callable[[str], None],
    deadline: Deadline | None,
    keep: Callable[[], int],
) -> Outcome:
    from sar.sweep.raybackend import RayBackend, check_nodes, connect

    ray = connect(address)
    try:
        hosts = check_nodes(ray, sweep.spec.out)
        nodes = [n["Resources"] for n in ray.nodes() if n.get("Alive")]
        for res in sweep.resources.values():  # a task runs on one node: it must fit the largest
            if not any(res.cpus <= n.get("CPU", 0) and res.gpus <= n.get("GPU", 0) for n in nodes):
                biggest = max(nodes, key=lambda n: (n.get("GPU", 0), n.get("CPU", 0)), default={})
                raise SarError(
                    f"a run asks for {res.cpus:g} CPU / {res.gpus:g} GPU but no node has that much (the "
                    f"largest: {biggest.get('CPU', 0):g} CPU / {biggest.get('GPU', 0):g} GPU); lower "
                    "resources in the spec"
                )
        cpus = ray.cluster_resources().get("CPU", 0)
        gpus = ray.cluster_resources().get("GPU", 0)
        names = ", ".join(sorted(set(hosts)))
        echo(
            f"sweep {sweep.spec.name}: Ray at {address or 'auto'}, {len(hosts)} nodes ({names}), "
            f"{cpus:g} CPUs, {gpus:g} GPUs"
        )

        def said(line: str) -> None:  # beside the scheduler's start / retry lines
            tqdm.write(line, file=sys.stderr)

        backend = RayBackend(ray, lambda p: sweep.resources[p.key], sweep.label, echo=said)
        return _scheduled(sweep, backend, poll_s, "ray", deadline, keep)
    finally:
        ray.shutdown()


def sweep_from_options(
    experiment: str,
    *,
    preset: str | None,
    seeds: str | None,
    methods: str | None,
    grid: Sequence[str],
    out: Path | None,
    name: str | None,
) -> SweepSpec:
    """The one-entry sweep that ``sar sweep EXPERIMENT [options]`` describes."""
    entry: dict[str, Any] = {"experiment": experiment, **parse_grid(grid)}
    if methods is not None:
        entry["methods"] = methods
    data: dict[str, Any] = {
        "name": name or experiment,
        "seeds": seeds if seeds is not None else "0",
        "runs": [entry],
    }
    if preset is not None:
        data["preset"] = preset
    return parse_spec(data, source="command line", out=out)


def load(spec: str, **options: Any) -> SweepSpec:
    """SPEC as a YAML file (``preset``, ``seeds``, ``name`` and ``out`` options override its top-level keys)
    or an experiment name with options."""
    if spec.endswith((".yaml", ".yml")) or Path(spec).is_file():
        if options.get("methods") is not None or options.get("grid"):
            raise SpecError(
                "--methods and --grid go with an experiment name; in a YAML file, put them in runs"
            )
        overrides = {k: options[k] for k in ("preset", "seeds", "name") if options.get(k) is not None}
        return load_spec(Path(spec), out=options.get("out"), overrides=overrides)
    return sweep_from_options(spec, **options)
