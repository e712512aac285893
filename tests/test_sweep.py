"""`sar sweep`: specs checked before anything starts (fast), and a smoke sweep of 4 tiny training runs on the
local backend and on a real Ray cluster on loopback, with a Ray worker killed in the middle of a run."""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

from conftest import wait_until
from sar.experiments.phases import EvalPhase, SynergyPhase, TrainPhase
from sar.mirror import small_files
from sar.sweep import Sweep, load
from sar.sweep.spec import SpecError, load_spec, parse_spec

SMOKE4 = {
    "name": "smoke4",
    "preset": "smoke",
    "seeds": [0],
    # play, synergies, SAR-RL at phi 0.66 (the reorient run every ablation builds on), and SAR-RL at
    # phi 0.33 and 1: four training runs, the last three after the one shared play run and fit
    "runs": [{"experiment": "reorient-phi", "phi": [0.33, 1.0]}],
}


def _sar(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None, timeout: float = 600):
    return subprocess.run(
        [sys.executable, "-m", "sar.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=timeout,
    )


def _write(path: Path, data: object) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# ---------------------------------------------------------------- specs (fast)
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"runs": [{"experiment": "hand"}]}, "unknown experiment 'hand'; choose one of reorient, locomotion"),
        ({"runs": [{"experiment": "reorient", "methods": ["sar", "ppo"]}]}, "unknown method 'ppo'"),
        ({"runs": [{"experiment": "reorient", "phi": [0.5]}]}, r"\(reorient\): unknown parameter 'phi'"),
        ({"runs": [{"experiment": "reorient-phi", "n": [5]}]}, "unknown parameter 'n'; valid: experiment"),
        ({"runs": [{"experiment": "reorient-phi", "phi": [0.2, 1.5]}]}, r"phi: each value .* \[0, 1\]"),
        ({"runs": [{"experiment": "reorient-first-last", "variant": ["middle"]}]}, "unknown value 'middle'"),
        (
            {"preset": "turbo"},
            "unknown preset 'turbo'; choose one of smoke, quick, fast, paper-samples, paper",
        ),
        ({"seeds": [0, "one"]}, "seeds must be a list of integers"),
        ({"seeds": [1, 1]}, "seeds repeat"),
        ({"resources": {"cpus": 0}}, r"resources.cpus must be at least 0.01"),
        ({"resources": {"gpus": 1e-5}}, r"resources.gpus must be 0 or at least 0.01"),
        ({"seeds": [-1]}, "seeds must be a list of integers >= 0"),
        ({"runs": [{"experiment": "reorient", "methods": 5}]}, r"methods must be a list like \[sar, e2e\]"),
        ({"out": None}, "out must be a folder path"),
        ({"resources": {"tpus": 1}}, "unknown parameter 'tpus'"),
        ({"resources": {"prefer": {"CPU": 2}}}, r"prefer: 'CPU' is not a custom Ray resource \(cpus and"),
        ({"resources": {"prefer": {"node2": 0}}}, r"resources.prefer.node2 must be a number > 0"),
        ({"resources": {"prefer": ["node2"]}}, r"prefer: a mapping of custom Ray resources"),
        ({"retries": -1}, "retries must be an integer >= 0"),
        ({"workers": 4}, "unknown parameter 'workers'; valid: name, out, preset"),
        ({"runs": []}, "runs must be a non-empty list"),
        ({"name": "a b"}, "must be letters, digits"),
        ({"runs": [{"experiment": "reorient", "hold": " "}]}, r"\(reorient\).hold must be the reason"),
        ({"runs": [{"experiment": "reorient-phi", "hold": True}]}, r"hold must be the reason in words, e.g."),
    ],
)
def test_a_bad_spec_is_refused_with_the_field_and_the_fix(change, message):
    with pytest.raises(SpecError, match=message):
        parse_spec({**SMOKE4, **change})


def test_a_preferred_node_is_kept_in_the_spec_and_shown_by_the_dry_run(tmp_path):
    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    prefer = {"cpus": 1, "prefer": {"node:10.0.0.2": 0.01}}
    spec = parse_spec({**SMOKE4, "runs": [{**entry, "resources": prefer}]}, out=tmp_path)
    assert dict(spec.runs[0].resources.prefer) == {"node:10.0.0.2": 0.01}
    lines = Sweep.of(spec).describe()
    train = [line for line in lines if "seed0/e2e:" in line]
    assert train and train[0].endswith("[1 CPU, on Ray preferring node:10.0.0.2: 0.01]")


def test_a_held_entry_is_planned_and_costed_but_never_started(tmp_path):
    """evidence.yaml's item 7 waits for issue 19's pick: `--until` must not fill a free core with it."""
    from datetime import datetime, timedelta

    from sar.sweep import run_sweep

    why = "waits for the time-to-result pick"
    shipped = {"experiment": "reorient", "methods": ["sar"], "transfer": False}
    waiting = {"experiment": "reorient", "methods": ["curr"], "transfer": False, "hold": why}
    spec = parse_spec({"preset": "quick", "seeds": [0], "runs": [shipped, waiting]}, out=tmp_path / "a")
    assert spec.to_dict()["runs"][1]["hold"] == why and "hold" not in spec.to_dict()["runs"][0]
    sweep = Sweep.of(spec)
    held = {sweep.label(p) for p in sweep.phases if p.key in sweep.held}
    assert held == {"reorient/quick/seed0/curr", "reorient/quick/seed0/curr/eval"}  # play is shared: it runs
    assert {sweep.label(p) for p in sweep.runnable} == {sweep.label(p) for p in sweep.phases} - held
    lines = sweep.describe(jobs=2, until=datetime.now() + timedelta(days=30))
    assert f"  held, never started by a sweep (2 phases): {why}" in lines
    assert any(x.startswith("  [held  ] reorient/quick/seed0/curr: train curr") for x in lines)
    (forecast,) = [x for x in lines if "training runs to finish:" in x]
    assert "seed0/sar" in forecast and "curr" not in forecast
    hours, _, _ = sweep.estimate()  # held runs still count in what is left, and are said apart
    ((folder, runs, total, held_runs, held_hours),) = sweep.left_by_folder()
    assert (folder, runs, held_runs) == ("reorient/quick", 3, 1) and total == pytest.approx(hours)
    curr = next(p for p in sweep.phases if sweep.label(p) == "reorient/quick/seed0/curr")
    assert held_hours == pytest.approx(sweep.seconds_left(curr, sweep.speeds()[0]) / 3600)
    (left,) = [x for x in lines if x.startswith("  left: ")]
    assert f"about {hours:.1f} core-hours, {held_hours:.1f} of them held (" in left
    assert next(x for x in sweep.table(None) if "seed0/curr " in x).startswith("held ")
    # an entry whose every phase is held: a sweep starts nothing, writes nothing and says why
    alone = Sweep.of(parse_spec({"preset": "quick", "seeds": [0], "runs": [waiting]}, out=tmp_path / "b"))
    assert not alone.runnable and len(alone.held) == 3  # play, RL+Curr, its evaluation
    said: list[str] = []
    outcome = run_sweep(alone, backend="local", address=None, jobs=1, command="sar sweep", echo=said.append)
    assert outcome is None and not (tmp_path / "b").exists()
    assert said[0].startswith("sweep sweep: every phase not held is done; 3 phases held (the hold of their")
    two = [waiting, {**waiting, "experiment": "locomotion"}]
    folders = Sweep.of(parse_spec({"preset": "quick", "seeds": [0], "runs": [shipped, *two]}, out=tmp_path))
    (line,) = [x for x in folders.describe(jobs=1) if x.startswith("  left by folder: ")]
    assert re.search(r"locomotion/quick [\d.]+ core-hours \(2 runs, held\)", line)  # play and RL+Curr
    # reorient/quick: play and SAR-RL run, its RL+Curr is held
    assert re.search(r"reorient/quick [\d.]+ core-hours \(3 runs, 1 of them held: [\d.]+ core-hours\)", line)


def test_a_bad_spec_is_refused_before_anything_starts(tmp_path):
    out = tmp_path / "results"
    bad = _write(tmp_path / "bad.yaml", {**SMOKE4, "runs": [*SMOKE4["runs"], {"experiment": "legs"}]})
    done = _sar("sweep", str(bad), "--out", str(out), timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"sar: error: {bad}: runs[1]: unknown experiment 'legs'; choose one of reorient, locomotion, "
        "shadowhand-transfer, shadowhand-reorient, humanoid, reorient-phi, reorient-phi-posthoc, "
        "reorient-first-last, "
        "reorient-random, reorient-decoding"
    ]
    assert not out.exists()  # nothing planned, written or started
    broken = tmp_path / "broken.yaml"
    broken.write_text("runs:\n  - experiment: reorient\n   methods: [sar]\n")
    with pytest.raises(SpecError, match=r"not valid YAML at line 3"):
        load_spec(broken)
    assert _sar("sweep", str(tmp_path / "none.yaml"), timeout=120).returncode == 2
    option = _sar("sweep", "reorient-random", "--grid", "phi=0.5", "--out", str(out), timeout=120)
    assert option.returncode == 2 and "unknown parameter 'phi'" in option.stderr and not out.exists()


EXAMPLES = sorted((Path(__file__).parents[1] / "examples" / "sweeps").glob("*.yaml"))


@pytest.mark.parametrize("example", EXAMPLES, ids=[e.stem for e in EXAMPLES])
def test_the_shipped_sweep_files_are_valid(example, tmp_path):
    sweep = Sweep.of(load_spec(example, out=tmp_path))
    assert sweep.phases and all(p.key.is_relative_to(tmp_path) for p in sweep.phases)


def test_a_mirror_inside_the_results_or_holding_them_is_refused_with_the_fix(tmp_path):
    spec, out = _write(tmp_path / "smoke4.yaml", SMOKE4), tmp_path / "out"
    cases = ((str(out / "copy"), out / "copy", out), (f"reorient={tmp_path}", tmp_path, out / "reorient"))
    for value, dest, src in cases:
        bad = _sar("sweep", str(spec), "--out", str(out), "--mirror", value, "--dry-run")
        assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
            f"sar: error: --mirror {value!r}: {dest} and {src} contain one another; give a folder outside "
            "the results"
        ], bad.stderr


def test_a_ray_address_nobody_answers_at_fails_at_once(tmp_path):
    spec = _write(tmp_path / "smoke4.yaml", SMOKE4)
    port = _free_port()  # bound and released: nothing listens there now
    start = time.monotonic()
    done = _sar("sweep", str(spec), "--out", str(tmp_path / "out"), "--backend", "ray", "--address",
                f"127.0.0.1:{port}", timeout=120)  # fmt: skip
    assert done.returncode == 2 and time.monotonic() - start < 60
    assert done.stderr.strip().splitlines() == [
        f"sar: error: no Ray cluster answers at 127.0.0.1:{port} (Connection refused); start one with "
        "`ray start --head` or check the address"
    ]
    local = _sar("sweep", str(spec), "--address", f"127.0.0.1:{port}", timeout=120)
    assert local.returncode == 2 and "--address goes with --backend ray" in local.stderr


def test_the_estimate_takes_a_runs_speed_on_a_core_of_its_own(tmp_path):
    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    spec = parse_spec({"preset": "quick", "seeds": [0], "runs": [entry]}, out=tmp_path)
    sweep = Sweep.of(spec)
    train = [p for p in sweep.phases if isinstance(p, TrainPhase)]
    assert [p.config.method.value for p in train] == ["e2e"]
    # nothing measured yet: 30 updates/s, i.e. 120 samples/s at the quick agent's 0.25 updates per sample
    hours, left, source = sweep.estimate()
    assert source == "assumed 30 updates/s per core" and hours == pytest.approx(left / 120 / 3600)
    paper = Sweep.of(parse_spec({"preset": "paper", "seeds": [0], "runs": [entry]}, out=tmp_path / "paper"))
    hours, left, _ = paper.estimate()  # one update per sample: 30 samples/s
    assert left == 3_000_000 and hours == pytest.approx(left / 30 / 3600)
    run = Path(train[0].run_dir)
    run.mkdir(parents=True)
    # warm-up rows (no updates, fast), then ten windows of 5,000 samples: at 60 samples/s on a core of its
    # own, three shared at 30, the last starved at 2.5 (the mean since the start would carry those along)
    header = "step,episodes,train/return,train/success_any,train/sps,time/train_s"
    step = train[0].config.agent.learning_starts  # the first row at or after it starts the first window
    clock = step / 2500
    rows = [f"{step // 2},1,0.0,0.0,2500.0,{clock / 2:.2f}", f"{step},2,0.0,0.0,2500.0,{clock:.2f}"]
    for speed in [60, 30, 60, 60, 30, 60, 60, 30, 60, 2.5]:
        for _ in range(5):
            step, clock = step + 1000, clock + 1000 / speed
            rows.append(f"{step},0,0.0,0.0,{step / clock:.3f},{clock:.2f}")
    (run / "metrics.csv").write_text("\n".join([header, *rows]) + "\n")
    (run / "checkpoint").mkdir()  # a run stopped after its last checkpoint (without one it starts over)
    (run / "checkpoint" / "state.json").write_text(f'{{"num_timesteps": {step - 3000}}}')
    hours, left, source = sweep.estimate()
    assert left == train[0].steps - step and "measured by 1 of its runs, none recorded on this CPU" in source
    assert hours == pytest.approx(left / 60 / 3600, rel=1e-3)  # not 2.5, nor a mean dragged down to ~13


def test_the_dry_run_says_what_each_experiment_folder_still_costs(tmp_path):
    """evidence.yaml's items are folders of their own (reorient/paper-samples, locomotion/medium, ...)."""
    runs = [{"experiment": e, "methods": ["e2e"], "transfer": False} for e in ("reorient", "locomotion")]
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0, 1], "runs": runs}, out=tmp_path))
    folders = sweep.left_by_folder()
    expected = [("reorient/quick", 2, 0), ("locomotion/quick", 2, 0)]
    assert [(f.folder, f.runs, f.held_runs) for f in folders] == expected
    for folder, _, hours, *_ in folders:  # nothing measured: 120 samples/s at 0.25 updates per sample
        samples = sum(p.steps for p in sweep.phases if isinstance(p, TrainPhase) and folder in str(p.key))
        assert hours == pytest.approx(samples / 120 / 3600)
    assert sum(f.hours for f in folders) == pytest.approx(sweep.estimate()[0])
    lines = sweep.describe(jobs=1)
    (line,) = [x for x in lines if x.startswith("  left by folder: ")]
    parts = [f"{f.folder} {f.hours:.1f} core-hours (2 runs)" for f in folders]
    assert line == "  left by folder: " + ", ".join(parts)
    assert "held" not in next(x for x in lines if x.startswith("  left: "))  # nothing held: not said


METRICS_HEADER = "step,episodes,train/return,train/success_any,train/sps,time/train_s"


def _measured_run(phase: TrainPhase, speeds: list[float], sessions: list[tuple[int, dict]] = ()) -> None:
    """``phase``'s run folder with a metrics row every 1,000 samples from ``learning_starts``, each row at
    its samples/s in ``speeds``, and a ``sessions.jsonl`` line per (from_step, machine record) given."""
    from sar.provenance import SESSIONS_FILE

    run = Path(phase.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    start = phase.config.agent.learning_starts
    rows, clock = [], 0.0
    for i, speed in enumerate(speeds):
        clock += 1000 / speed if i else 0.0
        rows.append(f"{start + i * 1000},0,0.0,0.0,{speed},{clock:.3f}")
    (run / "metrics.csv").write_text("\n".join([METRICS_HEADER, *rows]) + "\n")
    if sessions:
        lines = [{"from_step": step, "software": {}, "machine": record} for step, record in sessions]
        (run / SESSIONS_FILE).write_text("".join(json.dumps(line) + "\n" for line in lines))


def test_the_estimate_prefers_runs_made_on_this_cpu(tmp_path):
    """A campaign resumed on a new machine has runs of the old one (sessions.jsonl names each one's CPU)."""
    from sar.provenance import cpu_kind, machine

    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0, 1], "runs": [entry]}, out=tmp_path))
    train = [p for p in sweep.phases if isinstance(p, TrainPhase)]
    # the old machine's CPU has this one's model name but other features (two "AMD EPYC" VMs, AVX2 and
    # AVX512-BF16, ran this campaign): its runs are not this CPU's
    this_cpu = {k: v for k, v in machine().items() if k != "boot_id"}  # this kind, not this machine's boot
    other = {**this_cpu, "isa": ["avx2"], "cpu_id": "another family"}
    for phase, speed, record in ((train[0], 60, other), (train[1], 120, this_cpu)):
        _measured_run(phase, [speed] * 30, [(0, record)])
    hours, left, source = sweep.estimate()
    assert f"measured by 1 of its runs on this CPU ({cpu_kind(machine())})" in source
    assert hours == pytest.approx(left / 120 / 3600, rel=1e-3)  # this CPU's 120, not the mean with 60


def test_the_estimate_prefers_the_samples_made_on_this_machine_since_its_boot(tmp_path, monkeypatch):
    """Two VMs of one CPU kind (both "vm", both AMD EPYC family 23 model 1) ran this campaign's updates at
    35.8 and 96 ms: a run's samples since this machine's boot (``boot_id``) count above its kind's."""
    from sar.provenance import machine

    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0, 1], "runs": [entry]}, out=tmp_path))
    train = [p for p in sweep.phases if isinstance(p, TrainPhase)]
    start = train[0].config.agent.learning_starts
    now = {**machine(), "boot_id": "this-boot"}
    before = {**now, "boot_id": "an-earlier-boot"}  # the same kind of CPU, another machine or boot
    # seed 0: all of it before, at 120 samples/s; seed 1: 30 rows at 120 before, then resumed here at 40
    for phase, speeds, sessions in (
        (train[0], [120] * 60, [(0, before)]),
        (train[1], [120] * 30 + [40] * 30, [(0, before), (start + 29_000, now)]),
    ):
        _measured_run(phase, speeds, sessions)
    with monkeypatch.context() as booted:
        booted.setattr("sar.sweep.machine", lambda: now)
        hours, left, source = sweep.estimate()
    assert (
        "measured by 2 of its runs on this CPU" in source
        and "those of 1 run on this machine since its boot" in source
    )
    assert hours == pytest.approx(left / 40 / 3600, rel=1e-3)  # this machine's 40, not the kind's 120
    hours, _, source = sweep.estimate()  # from another boot: the CPU kind's runs, both at 120 (p90)
    assert "on this CPU" in source and "since its boot" not in source
    assert hours == pytest.approx(left / 120 / 3600, rel=1e-3)


def test_a_sittings_deadline_measures_the_speeds_again_as_its_runs_make_windows_here(tmp_path, monkeypatch):
    """`sar sweep --until` on a new machine: its first choices have the CPU kind's speeds (120 samples/s,
    made on another boot); once its runs have made windows here (40), a free core's next choice after
    SPEEDS_REFRESH_S takes those. The clock moves on an event, not on a wait."""
    from datetime import datetime, timedelta

    from sar.provenance import machine
    from sar.sweep import SPEEDS_REFRESH_S

    now = {**machine(), "boot_id": "this-boot"}
    monkeypatch.setattr("sar.sweep.machine", lambda: now)
    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0, 1], "runs": [entry]}, out=tmp_path))
    ran, todo = [p for p in sweep.phases if isinstance(p, TrainPhase)]
    start = ran.config.agent.learning_starts
    _measured_run(ran, [120] * 30, [(0, {**now, "boot_id": "another-boot"})])
    clock = {"t": 0.0}
    deadline = sweep.deadline(datetime.now() + timedelta(days=9), clock=lambda: clock["t"])
    assert deadline.seconds_left(todo) == pytest.approx(todo.steps / 120, rel=1e-3)
    _measured_run(
        ran, [120] * 30 + [40] * 30, [(0, {**now, "boot_id": "another-boot"}), (start + 29_000, now)]
    )
    clock["t"] = SPEEDS_REFRESH_S - 1  # not yet measured again
    assert deadline.seconds_left(todo) == pytest.approx(todo.steps / 120, rel=1e-3)
    clock["t"] = SPEEDS_REFRESH_S
    assert deadline.seconds_left(todo) == pytest.approx(todo.steps / 40, rel=1e-3)
    fixed = sweep.deadline(datetime.now() + timedelta(days=9), {"": [30.0]})  # given speeds stay as given
    assert fixed.seconds_left(todo) == pytest.approx(todo.steps / 120, rel=1e-3)


def test_a_run_on_this_machine_sets_the_speed_of_its_own_learner_only(tmp_path, monkeypatch):
    """A CrossQ ``fast`` run resumed on this machine, SAC ``quick`` runs measured on another of its kind:
    the SAC runs keep their learner's speed (key by key), the CrossQ ones take this machine's."""
    from sar.provenance import machine

    now = {**machine(), "boot_id": "this-boot"}
    monkeypatch.setattr("sar.sweep.machine", lambda: now)
    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    runs = [{**entry, "preset": "quick"}, {**entry, "preset": "fast"}]
    sweep = Sweep.of(parse_spec({"seeds": [0, 1], "runs": runs}, out=tmp_path))
    train = {sweep.label(p): p for p in sweep.phases if isinstance(p, TrainPhase)}
    measured = (
        ("reorient/quick/seed0/e2e", 120, "an-earlier-boot"),
        ("reorient/fast/seed0/e2e", 40, "this-boot"),
    )
    for label, speed, boot in measured:
        _measured_run(train[label], [speed] * 30, [(0, {**now, "boot_id": boot})])
    speeds, source = sweep.speeds()
    assert "those of 1 run on this machine since its boot" in source
    for label, speed in (("reorient/quick/seed1/e2e", 120), ("reorient/fast/seed1/e2e", 40)):
        phase = train[label]
        assert sweep.seconds_left(phase, speeds) == pytest.approx(phase.steps / speed, rel=1e-3)


def test_the_estimate_takes_the_speed_of_runs_with_the_same_learner(tmp_path):
    """evidence.yaml's ``fast`` runs (CrossQ at a quarter of its widths) on the env of the SAC ``quick``
    runs: each is estimated at its own learner's measured speed, not at the mean of the env's runs."""
    from dataclasses import replace

    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    runs = [{**entry, "preset": "quick"}, {**entry, "preset": "fast"}]
    sweep = Sweep.of(parse_spec({"seeds": [0, 1], "runs": runs}, out=tmp_path))
    train = {sweep.label(p): p for p in sweep.phases if isinstance(p, TrainPhase)}
    for label, speed in (("reorient/quick/seed0/e2e", 120), ("reorient/fast/seed0/e2e", 80)):
        _measured_run(train[label], [speed] * 30)
    speeds, _ = sweep.speeds()
    for label, speed in (("reorient/quick/seed1/e2e", 120), ("reorient/fast/seed1/e2e", 80)):
        phase = train[label]
        assert sweep.seconds_left(phase, speeds) == pytest.approx(phase.steps / speed, rel=1e-3)
    # a learner no run has measured yet: its env's runs, all learners together (the mean of 120 and 80)
    fast = train["reorient/fast/seed1/e2e"]
    agent = replace(fast.config.agent, n_critics=5)
    other = replace(fast, config=replace(fast.config, agent=agent), run_dir=tmp_path / "other")
    assert sweep.seconds_left(other, speeds) == pytest.approx(other.steps / 100, rel=1e-3)
    # an env no run has measured (the legs' terrains before their runs): its learner's runs on any env
    elsewhere = replace(
        fast, config=replace(fast.config, env_id="myoHandReorientID-v0"), run_dir=tmp_path / "id"
    )
    assert sweep.seconds_left(elsewhere, speeds) == pytest.approx(elsewhere.steps / 80, rel=1e-3)


def test_a_run_set_to_train_again_counts_from_zero_whatever_its_old_table_says(tmp_path):
    """A results folder seeded from the exports, with a play run's done.json deleted to train it again (its
    weights are gone): its metrics.csv runs to the end, and it starts over."""
    import json

    entry = {"experiment": "reorient", "methods": ["e2e"], "transfer": False}
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0], "runs": [entry]}, out=tmp_path))
    (phase,) = [p for p in sweep.phases if isinstance(p, TrainPhase)]
    run = Path(phase.run_dir)
    run.mkdir(parents=True)
    header = "step,episodes,train/return,train/success_any,train/sps,time/train_s"

    def table(last: int) -> None:
        rows = [f"{step},0,0.0,0.0,100.0,{step / 100:.1f}" for step in range(1000, last + 1, 1000)]
        (run / "metrics.csv").write_text("\n".join([header, *rows]) + "\n")

    table(phase.steps)  # the old run's whole table, no checkpoint: it starts over
    assert phase.steps_done() == 0 and sweep.estimate()[1] == phase.steps
    assert sweep.state(phase) == "todo"
    every = phase.config.checkpoint_every
    table(every)  # a live run before its first checkpoint (or one that died there): its rows count
    assert phase.steps_done() == every
    table(4 * every)  # with a checkpoint, the rows are the run's own: it resumes there
    (run / "checkpoint").mkdir()
    (run / "checkpoint" / "state.json").write_text(json.dumps({"num_timesteps": 3 * every}))
    assert phase.steps_done() == 4 * every and sweep.state(phase) == "resume"


def test_the_dry_run_costs_apart_the_finished_runs_whose_weights_are_gone(tmp_path):
    """locomotion/medium's play run came back from the exports without weights: RL+Curr cannot start until
    it trains again, and those samples are in no estimate (its done.json says finished), so the dry run says
    them apart, once per run, however many phases need it."""
    entries = [{"experiment": "reorient", "methods": ["curr", "sar"], "transfer": False}]
    sweep = Sweep.of(parse_spec({"preset": "quick", "seeds": [0], "runs": entries}, out=tmp_path))
    play = next(p for p in sweep.phases if isinstance(p, TrainPhase) and p.config.method.value == "play")
    assert sweep.to_train_again() == []  # nothing finished yet
    play.run_dir.mkdir(parents=True)
    (play.run_dir / "done.json").write_text(json.dumps({"num_timesteps": play.steps}))
    assert sweep.to_train_again() == [play]  # RL+Curr and the synergy fit both need it: named once
    hours = play.steps / 120 / 3600  # nothing measured: 120 samples/s at 0.25 updates per sample
    (line,) = [x for x in sweep.describe(jobs=1) if x.startswith("  to train again")]
    assert f"about {hours:.1f} core-hours (reorient/quick/seed0/play {hours:.1f})" in line
    assert "not in the hours above" in line and sweep.estimate()[1] == sum(
        p.steps for p in sweep.phases if isinstance(p, TrainPhase) and p is not play
    )
    assert not any(x.startswith("  made from the old weights") for x in sweep.describe(jobs=1))
    # its synergies were fitted from the old weights: the plan says to fit them again while nothing uses them
    fit = next(p for p in sweep.phases if isinstance(p, SynergyPhase))
    fit.out_dir.mkdir(parents=True)
    (fit.out_dir / "fit.json").write_text("{}")
    (made,) = [x for x in sweep.describe(jobs=1) if x.startswith("  made from the old weights")]
    assert f"reorient/quick/seed0/synergies (nothing has started from it: delete {fit.out_dir} " in made
    sar = next(p for p in sweep.phases if isinstance(p, TrainPhase) and p.config.method.value == "sar")
    (sar.run_dir / "checkpoint").mkdir(parents=True)  # SAR-RL has started from them: they stay
    (sar.run_dir / "checkpoint" / "state.json").write_text(json.dumps({"num_timesteps": 1000}))
    (made,) = [x for x in sweep.describe(jobs=1) if x.startswith("  made from the old weights")]
    assert made.endswith("reorient/quick/seed0/synergies (keep it: reorient/quick/seed0/sar started from it)")
    (play.run_dir / "final").mkdir()  # its weights are here: nothing to train again, no line
    assert sweep.to_train_again() == []
    assert not any(x.startswith(("  to train again", "  made from")) for x in sweep.describe(jobs=1))


def test_entries_share_their_play_run_and_the_plan_orders_dependencies(tmp_path):
    spec = parse_spec(
        {
            "preset": "smoke",
            "seeds": [0, 1],
            "runs": [
                {"experiment": "reorient", "methods": ["sar", "e2e"], "transfer": False},
                {"experiment": "reorient-phi", "phi": [0.0, 0.66, 1.0], "resources": {"cpus": 2}},
            ],
        },
        out=tmp_path,
    )
    sweep = Sweep.of(spec)
    keys = [p.key for p in sweep.phases]
    assert len(keys) == len(set(keys))
    plays = [p for p in sweep.phases if isinstance(p, TrainPhase) and p.config.method.value == "play"]
    assert [p.key.relative_to(tmp_path) for p in plays] == [
        Path(f"reorient/smoke/seed{s}/play") for s in (0, 1)
    ]
    # phi 0.66 is the reorient run itself: planned once, not again under ablations/
    phi_runs = {p.key.name for p in sweep.phases if "ablations" in p.key.parts and isinstance(p, TrainPhase)}
    assert phi_runs == {"phi-0", "phi-1"}
    position = {k: i for i, k in enumerate(keys)}
    for phase in sweep.phases:
        assert all(position[n] < position[phase.key] for n in phase.needs if n in position)
    # resources: the phi entry's training runs ask for 2 CPUs, the shared ones keep the first entry's 1
    assert sweep.resources[tmp_path / "reorient/smoke/seed0/ablations/phi/phi-1"].cpus == 2
    assert sweep.resources[tmp_path / "reorient/smoke/seed0/play"].cpus == 1
    assert all(sweep.resources[p.key].cpus == 1 for p in sweep.phases if isinstance(p, EvalPhase))
    # the spec as run names every default
    written = spec.to_dict()
    assert written["runs"][0]["methods"] == ["sar", "e2e"] and written["runs"][1]["phi"] == [0.0, 0.66, 1.0]
    # the command-line form of one entry
    one = load("reorient-phi", preset="smoke", seeds="0,1", methods=None, grid=["phi=0.2,1"], out=tmp_path,
               name=None)  # fmt: skip
    assert one.runs[0].grid == (0.2, 1.0) and one.runs[0].seeds == (0, 1) and one.name == "reorient-phi"


# ---------------------------------------------------------------- real runs, real Ray (slow)
RAY = str(Path(sys.executable).parent / "ray")  # the CLI installed beside this Python


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_env(multi_node: bool) -> dict[str, str]:
    return {
        **os.environ,
        "RAY_AUTH_TOKEN": secrets.token_hex(32),
        # 0: Ray replaces 127.0.0.1 with the machine's outward address unless told that this is a
        # one-machine cluster; with this every Ray process listens on loopback only. 1: nodes may join, each
        # on its own loopback address (--node-ip-address), so still nothing listens outside this machine
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1" if multi_node else "0",
        # Ray starts its workers at niceness 15; beside the other tests (pytest-xdist) they would get a core
        # only when nothing else wants it. 0, as Ray's own job manager sets for job drivers
        "RAY_worker_niceness": "0",
    }


def _ray_start(args: list[str], env: dict[str, str], address: str, nodes: int) -> subprocess.Popen:
    """`ray start --block ARGS` as a user would run it, once `ray status` shows ``nodes`` live nodes."""
    node = subprocess.Popen(
        [RAY, "start", "--block", "--num-gpus=0", "--disable-usage-stats", *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )  # fmt: skip
    deadline = time.time() + 120
    while True:
        check = subprocess.run(
            [RAY, "status", f"--address={address}"], capture_output=True, text=True, env=env
        )
        active = check.stdout.split("Active:", 1)[-1].split("Pending:", 1)[0]
        if check.returncode == 0 and active.count("node_") >= nodes:
            return node
        if node.poll() is not None or time.time() > deadline:
            node.kill()
            pytest.fail(
                f"ray start {' '.join(args)} failed: {node.stdout.read() if node.stdout else ''}"[-3000:]
            )
        time.sleep(1)


def _ray_stop(*nodes: subprocess.Popen) -> None:
    """SIGTERM to each blocking `ray start` (it stops that node's processes), last started first."""
    for node in reversed(nodes):
        node.send_signal(signal.SIGTERM)
        try:
            node.wait(timeout=60)
        except subprocess.TimeoutExpired:
            node.kill()


@pytest.fixture(scope="module")
def ray_cluster():
    """`ray start --head` on 127.0.0.1 with 2 CPUs (two worker processes at once), token authentication on,
    as a user would start it; stopped when the module ends."""
    pytest.importorskip("ray")
    temp = tempfile.mkdtemp(prefix="sar-ray-", dir="/tmp")  # Ray's socket paths must stay short
    env = _ray_env(multi_node=False)
    port = _free_port()
    address = f"127.0.0.1:{port}"
    head = _ray_start(
        ["--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", f"--temp-dir={temp}"], env, address, nodes=1,
    )  # fmt: skip
    yield address, env
    _ray_stop(head)
    shutil.rmtree(temp, ignore_errors=True)  # the cluster's sessions and logs (~MBs), left in /tmp before


def _files(root: Path) -> set[str]:
    """Every file under ``root``, TensorBoard event files by folder only (their names hold time and pid)."""
    names = set()
    for path in root.rglob("*"):
        if path.is_file():
            rel = path.relative_to(root)
            names.add(str(rel.parent / "events.out.tfevents") if rel.parent.name == "tb" else str(rel))
    return names


def _attempts(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "attempts.jsonl").read_text().splitlines()]


def _live_glob(root: Path, pattern: str) -> list[Path]:
    """``root.glob(pattern)`` under a running sweep: a checkpoint directory rotated away (``checkpoint.1`` ->
    ``checkpoint.2``) between being listed and being entered makes that glob fail; such a look finds nothing
    this time and the caller looks again."""
    try:
        return sorted(root.glob(pattern))
    except FileNotFoundError:
        return []


def _train_dirs(root: Path) -> list[Path]:
    return sorted(p.parent for p in root.rglob("config.yaml"))


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    here = tmp_path_factory.mktemp("local")
    spec = _write(here / "smoke4.yaml", SMOKE4)
    done = _sar("sweep", str(spec), "--out", str(here / "out"), "--jobs", "2", "--mirror", str(here / "kept"))
    assert done.returncode == 0, done.stderr[-3000:]
    return here / "out", done


@pytest.mark.myosuite
@pytest.mark.slow
def test_local_sweep_runs_every_phase_once_and_a_rerun_does_nothing(local_sweep):
    out, done = local_sweep
    runs = _train_dirs(out)
    assert len(runs) == 4
    for run in runs:
        assert json.loads((run / "done.json").read_text())["num_timesteps"] == 600
        assert [a["event"] for a in _attempts(run)] == ["start", "end"]
    status = json.loads((out / "sweeps" / "smoke4" / "status.json").read_text())
    assert {p["status"] for p in status["phases"]} == {"done"} and len(status["phases"]) == 8
    assert re.search(r"done \d/8 running \d failed 0 pending \d", done.stderr)  # the live line
    assert (out / "reorient" / "smoke" / "summary-reorient-phi.csv").is_file()
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    again = _sar("sweep", str(out.parent / "smoke4.yaml"), "--out", str(out), "--jobs", "2")
    assert again.returncode == 0, again.stderr[-3000:]
    assert "all 8 phases are already done; nothing to run" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before  # nothing touched


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_mirror_keeps_every_finished_phase_and_a_folder_seeded_from_it_is_done(local_sweep, tmp_path):
    """--mirror DIR: the small files of every phase (no weights, no checkpoints), byte for byte; a new
    results folder seeded from them is a finished sweep, as after a machine with its results disk is lost."""
    out, _ = local_sweep
    kept = out.parent / "kept"
    copies = {p.relative_to(kept): p.read_bytes() for p in kept.rglob("*") if p.is_file()}
    assert copies == {rel: (out / rel).read_bytes() for rel in small_files(out)}
    assert {p.name for p in out.rglob("*.zip")} and not any(p.suffix == ".zip" for p in copies)
    assert Path("reorient/smoke/summary-reorient-phi.csv") in copies
    finished = {rel.parent for rel in copies if rel.name == "done.json"}
    assert finished == {run.relative_to(out) for run in _train_dirs(out)}
    seeded = tmp_path / "seeded"
    shutil.copytree(kept, seeded)
    plan = _sar("sweep", str(out.parent / "smoke4.yaml"), "--out", str(seeded), "--dry-run")
    assert plan.returncode == 0 and "8 phases" in plan.stdout and "; 8 done" in plan.stdout, plan.stdout
    # the same, by the sweep itself: a new results folder with --mirror gets the finished phases back
    new, spec = tmp_path / "new", str(out.parent / "smoke4.yaml")
    kept = shutil.copytree(
        kept, tmp_path / "kept", copy_function=shutil.copy2
    )  # the fixture's stays as it is
    plan = _sar("sweep", spec, "--out", str(new), "--mirror", str(kept), "--dry-run")
    assert plan.returncode == 0 and "; 8 done" not in plan.stdout and not new.exists(), plan.stdout
    assert (
        f"{new.resolve()} is new (no file in it); the sweep (without --dry-run) first puts back"
        in plan.stdout
    )
    back = _sar("sweep", spec, "--out", str(new), "--mirror", str(kept))
    assert back.returncode == 0 and "all 8 phases are already done; nothing to run" in back.stdout, (
        back.stdout
    )
    assert f"put back {len(copies)} small files of finished phases from {kept.resolve()}" in back.stdout
    assert {rel: (new / rel).read_bytes() for rel in copies} == copies


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_phase_is_mirrored_as_it_finishes_and_survives_a_killed_sweep(tmp_path):
    """The copy is made when the phase ends, not at the sweep's end: kill -9 of the driver right after
    still leaves it there, whole."""
    spec = _write(tmp_path / "smoke4.yaml", SMOKE4)
    out, kept = tmp_path / "out", tmp_path / "kept"
    log = (tmp_path / "sweep.err").open("w+")
    sweep = subprocess.Popen(
        [sys.executable, "-m", "sar.cli", "sweep", str(spec), "--out", str(out), "--jobs", "1", "--mirror",
         f"reorient={kept}"],
        stdout=subprocess.DEVNULL, stderr=log, start_new_session=True,
    )  # fmt: skip
    play = Path("smoke/seed0/play/done.json")
    wait_until((kept / play).is_file, "the play run's copy", sweep, log=tmp_path / "sweep.err")
    finished = [run for run in _train_dirs(out) if (run / "done.json").is_file()]
    os.killpg(sweep.pid, signal.SIGKILL)
    sweep.wait(timeout=60)
    assert len(finished) < 4  # copied while the sweep went on, with later training runs still to finish
    copies = [p for p in kept.rglob("*") if p.is_file() and not p.name.endswith(".part")]
    assert kept / play.parent / "config.yaml" in copies and not list(kept.rglob("*.zip"))
    for copy in copies:  # every copy landed whole (one cut short by the kill is still under its .part name)
        assert copy.read_bytes() == (out / "reorient" / copy.relative_to(kept)).read_bytes(), copy


@pytest.mark.myosuite
@pytest.mark.slow
def test_ray_sweep_survives_a_killed_worker_and_matches_the_local_sweep(ray_cluster, local_sweep, tmp_path):
    address, env = ray_cluster
    local, _ = local_sweep
    spec = _write(tmp_path / "smoke4.yaml", SMOKE4)
    out = tmp_path / "out"
    log = (tmp_path / "sweep.out").open("w+"), (tmp_path / "sweep.err").open("w+")  # no pipe to fill up
    sweep = subprocess.Popen(
        [sys.executable, "-m", "sar.cli", "sweep", str(spec), "--out", str(out), "--backend", "ray",
         "--address", address],
        stdout=log[0], stderr=log[1], text=True, env=env,
    )  # fmt: skip
    # kill the Ray worker process of the first SAR-RL run seen between its checkpoint and its end
    victim, at, deadline = None, 0, time.time() + 400
    while victim is None and sweep.poll() is None and time.time() < deadline:
        for state in _live_glob(out, "reorient/smoke/seed0/**/checkpoint/state.json"):
            run_dir = state.parent.parent
            try:
                at = json.loads(state.read_text())["num_timesteps"]
            except (OSError, ValueError):  # being renamed into place
                continue
            if "play" in run_dir.parts or at >= 600 or not (run_dir / "attempts.jsonl").is_file():
                continue
            os.kill(_attempts(run_dir)[0]["pid"], signal.SIGKILL)
            victim = run_dir
            break
        time.sleep(0.05)
    sweep.wait(timeout=600)
    stderr = (tmp_path / "sweep.err").read_text()
    assert victim is not None, f"no run was caught between checkpoint and end\n{stderr[-3000:]}"
    assert sweep.returncode == 0, stderr[-3000:]
    label = victim.relative_to(out)
    assert re.search(
        rf"retry  {re.escape(str(label))} \(1/2\) from its checkpoint at step {at}: crashed", stderr
    )
    # every run finished exactly once; the killed one resumed from its checkpoint in a second attempt
    for run in _train_dirs(out):
        records = _attempts(run)
        ends = [r for r in records if r["event"] == "end"]
        assert [r["ending"] for r in ends] == ["done"], run
        starts = [r for r in records if r["event"] == "start"]
        if run == victim:
            assert [(s["attempt"], s["from_step"]) for s in starts] == [(1, 0), (2, at)] and at == 300
        else:
            assert len(starts) == 1, run
        assert json.loads((run / "done.json").read_text())["num_timesteps"] == 600
        steps = [float(line.split(",")[0]) for line in (run / "metrics.csv").read_text().splitlines()[1:]]
        assert steps == sorted(set(steps))  # no row twice: the retry dropped what it repeats
    status = json.loads((out / "sweeps" / "smoke4" / "status.json").read_text())
    assert {p["status"] for p in status["phases"]} == {"done"}
    assert {p["phase"]: p["tries"] for p in status["phases"]}[str(label)] == 2
    # the same run directories as the local sweep: files, configs (up to the results root), seeds, and
    # (deterministic on CPU) the same evaluation results
    assert _files(out) == _files(local)
    for run in _train_dirs(local):
        mine = (out / run.relative_to(local) / "config.yaml").read_text().replace(str(out), "ROOT")
        assert mine == (run / "config.yaml").read_text().replace(str(local), "ROOT")
    for result in local.rglob("eval/*.json"):
        if victim in (out / result.relative_to(local)).parents:
            continue  # resumed with freshly seeded envs (sar.train): a different, equally valid run
        mine = json.loads((out / result.relative_to(local)).read_text())
        theirs = json.loads(result.read_text())
        # what they scored: the same step; the hashes are of each sweep's own saved files
        assert mine.pop("scored")["step"] == theirs.pop("scored")["step"] == 600
        assert mine == theirs
    # and a finished sweep re-invoked on the cluster does nothing (it does not even connect)
    again = _sar("sweep", str(spec), "--out", str(out), "--backend", "ray", "--address", address, env=env)
    assert again.returncode == 0 and "already done; nothing to run" in again.stdout


# ---------------------------------------------------------------- two Ray nodes on loopback, one lost (slow)
HEAD_IP, NODE2_IP = "127.0.0.11", "127.0.0.12"
TWO_NODES = {
    "name": "two-nodes",
    "preset": "smoke",
    "seeds": [0],
    # SMOKE4's four training runs; those the first entry plans (play, SAR-RL at phi 0.66 and 0.33) ask for
    # node 2's own resource, a soft pin: play, the first to start, runs there
    "runs": [
        {"experiment": "reorient-phi", "phi": [0.33], "resources": {"cpus": 1, "prefer": {"node2": 1}}},
        {"experiment": "reorient-phi", "phi": [1.0]},
    ],
}


@pytest.fixture
def two_nodes():
    """A head (2 CPUs) on 127.0.0.11 and a second node (1 CPU and a custom resource ``node2``) joined to it
    with `ray start --address` from 127.0.0.12, each listening on its own loopback address."""
    pytest.importorskip("ray")
    temp = tempfile.mkdtemp(prefix="sar-ray2-", dir="/tmp")
    env = _ray_env(multi_node=True)
    port = _free_port()
    address = f"{HEAD_IP}:{port}"
    head = _ray_start(
        ["--head", f"--node-ip-address={HEAD_IP}", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", f"--temp-dir={temp}"], env, address, nodes=1,
    )  # fmt: skip
    node2 = _ray_start(
        [f"--address={address}", f"--node-ip-address={NODE2_IP}", "--num-cpus=1", '--resources={"node2": 1}'],
        env, address, nodes=2,
    )  # fmt: skip
    yield address, env, node2
    _ray_stop(head, node2)
    shutil.rmtree(temp, ignore_errors=True)


def _raylet_of(ip: str) -> int:
    """The pid of the raylet that serves the node at ``ip``."""
    for proc in Path("/proc").iterdir():
        try:
            args = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if (
            proc.name.isdigit()
            and args[0].endswith(b"/raylet")
            and f"--node_ip_address={ip}".encode() in args
        ):
            return int(proc.name)
    raise AssertionError(f"no raylet serves {ip}")


def _stopped_at_a_checkpoint(run_dir: Path, pid: int, sweep: subprocess.Popen) -> int:
    """Let the worker ``pid`` run in slices of 20 ms (SIGCONT / SIGSTOP) until ``run_dir`` has a complete
    checkpoint; returns its step with the worker stopped. Whatever the load on the machine, the worker only
    moves while this looks, so it cannot run past its checkpoint to the end unseen."""
    manifest = run_dir / "checkpoint" / "manifest.json"
    while not manifest.is_file():
        assert sweep.poll() is None, "the sweep ended before the pinned run checkpointed"
        os.kill(pid, signal.SIGCONT)
        time.sleep(0.02)
        os.kill(pid, signal.SIGSTOP)
    return json.loads((run_dir / "checkpoint" / "state.json").read_text())["num_timesteps"]


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_run_pinned_to_a_lost_node_is_retried_on_the_head_from_its_checkpoint(two_nodes, tmp_path):
    """Needs: a few free minutes of 2 cores, and loopback addresses besides 127.0.0.1 (Linux routes all of
    127.0.0.0/8 to lo). Waits on events only: the pinned run's start record, then its first checkpoint."""
    address, env, node2 = two_nodes
    spec = _write(tmp_path / "two-nodes.yaml", TWO_NODES)
    out = tmp_path / "out"
    log = (tmp_path / "sweep.out").open("w+"), (tmp_path / "sweep.err").open("w+")
    sweep = subprocess.Popen(
        [sys.executable, "-m", "sar.cli", "sweep", str(spec), "--out", str(out), "--backend", "ray",
         "--address", address],
        stdout=log[0], stderr=log[1], text=True, env=env,
    )  # fmt: skip
    pinned = out / "reorient" / "smoke" / "seed0" / "play"
    attempts = pinned / "attempts.jsonl"
    wait_until(  # its first attempt has started
        lambda: attempts.is_file() and attempts.read_text().strip(),
        "the pinned run's first attempt",
        sweep,
        log=tmp_path / "sweep.err",
    )
    first = _attempts(pinned)[0]
    assert first["node"] == NODE2_IP  # placed by its preferred resource
    worker = first["pid"]
    os.kill(worker, signal.SIGSTOP)
    at = _stopped_at_a_checkpoint(pinned, worker, sweep)
    # node 2 is lost: its raylet killed, and with it (as when a machine goes) the worker it ran
    os.kill(_raylet_of(NODE2_IP), signal.SIGKILL)
    os.kill(worker, signal.SIGKILL)
    node2.wait(timeout=120)  # its `ray start --block` notices and ends
    sweep.wait(timeout=900)
    stderr = (tmp_path / "sweep.err").read_text()
    assert sweep.returncode == 0, stderr[-3000:]
    label = pinned.relative_to(out)
    retried = rf"retry  {re.escape(str(label))} \(1/2\) from its checkpoint at step {at}: crashed"
    assert re.search(retried, stderr), stderr[-3000:]
    assert f"place  {label}: its worker or node was lost; asking without node2: 1" in stderr
    # the pinned run: a second attempt on the head, from the checkpoint; every run done exactly once, and
    # the runs that preferred node 2 but were submitted after it died ran on the head
    starts = [r for r in _attempts(pinned) if r["event"] == "start"]
    assert [(s["attempt"], s["node"], s["from_step"]) for s in starts] == [(1, NODE2_IP, 0), (2, HEAD_IP, at)]
    assert 0 < at < 600
    runs = _train_dirs(out)
    assert len(runs) == 4 and pinned in runs
    for run in runs:
        ends = [r["ending"] for r in _attempts(run) if r["event"] == "end"]
        assert ends == ["done"], run
        if run != pinned:
            assert [r["node"] for r in _attempts(run) if r["event"] == "start"] == [HEAD_IP], run
        assert json.loads((run / "done.json").read_text())["num_timesteps"] == 600
        steps = [float(line.split(",")[0]) for line in (run / "metrics.csv").read_text().splitlines()[1:]]
        assert steps == sorted(set(steps))  # no row twice
    for preferring in ("reorient/smoke/seed0/sar", "reorient/smoke/seed0/ablations/phi/phi-0.33"):
        assert re.search(
            rf"place  {preferring}: no live node offers node2: 1( any more)?; asking without", stderr
        )
    status = json.loads((out / "sweeps" / "two-nodes" / "status.json").read_text())
    assert {p["status"] for p in status["phases"]} == {"done"} and len(status["phases"]) == 8
