"""Each start and resume of a training run records its software and machine (sar.provenance); the
tests that train record and check real ones (tests/test_sound_runs.py)."""

from __future__ import annotations

import os
import shutil
from importlib.metadata import version

import pytest

from sar.provenance import (
    BOOT_ID,
    SESSIONS_FILE,
    cpu_kind,
    describe,
    distinct_kinds,
    machine,
    read_sessions,
    record_session,
    same_boot,
    same_kind,
    software,
)

pytestmark = pytest.mark.core


def test_a_session_line_holds_the_installed_versions_and_this_machine(tmp_path):
    line = record_session(tmp_path, 0)
    assert software()["numpy"] == version("numpy") and "python" in software()
    assert line["machine"]["cpu"] and line["machine"]["cores"] >= 1
    assert machine()["host"] == line["machine"]["host"]
    if BOOT_ID.is_file():  # Linux: this boot's id, which the sweep's estimate matches (tests/test_sweep.py)
        assert line["machine"]["boot_id"] == BOOT_ID.read_text().strip() and same_boot(
            line["machine"], machine()
        )
    assert not same_boot({}, {}) and not same_boot({**machine(), "boot_id": "another"}, machine())
    record_session(tmp_path, 25_000)
    with (tmp_path / SESSIONS_FILE).open("a") as f:
        f.write('{"from_step": 50')  # a line cut short by a process killed while writing it
    assert [s["from_step"] for s in read_sessions(tmp_path)] == [0, 25_000]
    assert read_sessions(tmp_path / "elsewhere") == []


def test_describe_names_each_distinct_machine_and_stack_once(tmp_path):
    def session(cpu, isa, mujoco):
        return {"machine": {"cpu": cpu, "isa": isa}, "software": {"mujoco": mujoco, "torch": "2.13.0+cpu"}}

    sessions = [
        session("Intel Xeon", ["avx512f"], "4.0.1"),
        session("Intel Xeon", ["avx512f"], "4.0.1"),
        session("AMD EPYC", [], "4.1.0"),
    ]
    assert describe(sessions) == (
        "3 sessions on Intel Xeon (avx512f) / AMD EPYC (no listed features); "
        "mujoco 4.0.1, torch 2.13.0+cpu / mujoco 4.1.0, torch 2.13.0+cpu"
    )
    assert describe(sessions[:1]) == "1 session on Intel Xeon (avx512f); mujoco 4.0.1, torch 2.13.0+cpu"
    assert describe([]) == "no session records"
    assert describe([{"machine": {}}]) == "1 session on unknown CPU (no listed features); versions unknown"


def test_two_cpus_of_one_model_name_are_two_kinds(tmp_path):
    """Two VMs of this project both said "AMD EPYC": one with AVX2 only, one with AVX512-BF16 (bf16 by
    `precision: auto`) at about twice its speed. Their runs' speeds and wall-clock must not be pooled."""
    old = {"cpu": "AMD EPYC", "isa": ["avx2"]}  # recorded before cpu_id was
    new = {"cpu": "AMD EPYC", "isa": ["avx512_bf16", "avx512f", "avx2"], "cpu_id": "AuthenticAMD family 26"}
    assert len({cpu_kind(old), cpu_kind(new), cpu_kind({**new, "cpu_id": "AuthenticAMD family 25"})}) == 3
    assert cpu_kind(old) == "AMD EPYC (avx2)"  # as describe() has always named it
    assert cpu_kind({k: v for k, v in new.items() if k != "cpu_id"}) != cpu_kind(new)
    assert cpu_kind({}) == "unknown CPU (no listed features)"
    assert same_kind(old, old) and not same_kind(old, new) and same_kind(new, {**new, "cpu_id": None})
    assert not same_kind(new, {**new, "cpu_id": "AuthenticAMD family 25"})
    unrecorded = {k: v for k, v in new.items() if k != "cpu_id"}
    assert same_kind(unrecorded, new)  # a run recorded before cpu_id was: its model and features decide
    assert distinct_kinds([old, new, unrecorded]) == sorted([cpu_kind(old), cpu_kind(new)])  # it folds in
    zen4 = {**new, "cpu_id": "AuthenticAMD family 25"}
    assert len(distinct_kinds([new, zen4, unrecorded])) == 3  # it could be either
    assert distinct_kinds([unrecorded]) == [cpu_kind(unrecorded)]  # no recorded kind to fold into
    assert distinct_kinds([{"cpu": "Intel Xeon"}] * 2) == ["Intel Xeon (no listed features)"]
    here = machine()
    record_session(tmp_path, 0)
    assert cpu_kind(read_sessions(tmp_path)[0]["machine"]) == cpu_kind(here)  # the kind a sweep compares
    if os.path.exists("/proc/cpuinfo") and "cpu family" in open("/proc/cpuinfo").read():
        assert "family" in here["cpu_id"] and here["cpu_id"] in cpu_kind(here)


def test_a_cut_line_keeps_to_itself_and_a_resume_forgets_sessions_after_its_checkpoint(tmp_path):
    from sar.provenance import drop_sessions_after

    record_session(tmp_path, 0)
    with (tmp_path / SESSIONS_FILE).open("a") as f:
        f.write('{"from_step": 50')  # a process killed while writing it
    record_session(tmp_path, 25_000)
    record_session(tmp_path, 50_000)  # its checkpoint at 75k was damaged: the next resume is from 25k
    assert [s["from_step"] for s in read_sessions(tmp_path)] == [0, 25_000, 50_000]
    drop_sessions_after(tmp_path, 25_000)
    assert [s["from_step"] for s in read_sessions(tmp_path)] == [0, 25_000]


def test_the_campaigns_pinned_stack_fits_the_declared_bounds():
    """examples/sweeps/evidence-constraints.txt pins the campaign's stack; a pin outside pyproject.toml's
    bounds would make `pip install -c ... -e .` fail on a new machine mid-campaign."""
    import tomllib
    from pathlib import Path

    from packaging.requirements import Requirement

    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    declared = [Requirement(r) for r in project["dependencies"]]
    declared += [Requirement(r) for extra in project["optional-dependencies"].values() for r in extra]
    bounds = {}
    for r in declared:
        bounds.setdefault(r.name.lower(), []).append(r.specifier)
    pins = {}
    for line in (root / "examples/sweeps/evidence-constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.lower()] = version
    assert {"torch", "stable-baselines3", "myosuite", "mujoco"} <= set(pins)
    for name, version in pins.items():
        assert name in bounds, f"{name} is pinned but not a dependency"
        outside = [str(spec) for spec in bounds[name] if not spec.contains(version)]
        assert not outside, f"{name}=={version} outside {outside}"


def _git(repo, *args):
    import subprocess

    subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_a_benchmarks_record_names_its_commit_and_says_when_the_checkout_differs(tmp_path, monkeypatch):
    from sar.provenance import commit, measured_with

    monkeypatch.setenv("GIT_CONFIG_GLOBAL", os.devnull)  # no signing or hooks of the user's
    assert commit(tmp_path) is None  # not a checkout: nothing to name
    _git(tmp_path, "init", "-q")
    (tmp_path / "docs").mkdir()
    (tmp_path / "bench.py").write_text("x = 1\n")
    (tmp_path / "docs" / "result.json").write_text("{}\n")
    _git(tmp_path, "add", "bench.py", "docs/result.json")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    head = commit(tmp_path)
    assert head and "+" not in head
    (tmp_path / "untracked.txt").write_text("results\n")  # untracked files (results, say) are not changes
    (tmp_path / "docs" / "result.json").write_text('{"new": 1}\n')  # nor a benchmark's JSON under docs/
    assert commit(tmp_path) == head == commit(tmp_path / "docs")
    (tmp_path / "bench.py").write_text("x = 2\n")
    assert commit(tmp_path) == head + "+changes" and commit(tmp_path, mark_changes=False) == head
    record = measured_with(tmp_path)
    assert record["commit"] == head + "+changes" and record["command"].startswith("python ")
    assert record["machine"] == machine() and record["software"] == software() and record["at"][:2] == "20"
    monkeypatch.setenv("PATH", str(tmp_path / "no-git-here"))  # git not installed: nothing to name
    assert commit(tmp_path) is None
