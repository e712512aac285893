"""A run made elsewhere warns before its pickles are loaded (sar.origin); `sar trust` adopts one."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from sar import origin
from sar.errors import SarError

SAR = [sys.executable, "-m", "sar.cli"]


@pytest.fixture
def key_home(tmp_path, monkeypatch):
    """This user's key in a fresh config folder; the once-per-run warning forgotten."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    origin._warn_once.cache_clear()
    yield tmp_path / "config"
    origin._warn_once.cache_clear()


def _run_dir(path: Path) -> Path:
    path.mkdir(parents=True)
    (path / "config.yaml").write_text("env_id: myoHandReorient8-v0\n")
    (path / "final").mkdir()
    return path


@pytest.mark.core
def test_a_stamped_run_is_mine_and_an_altered_or_foreign_one_is_not(key_home, tmp_path, monkeypatch):
    run = _run_dir(tmp_path / "run")
    assert not origin.is_mine(run)  # no record yet
    origin.stamp(run)
    assert origin.is_mine(run)
    assert stat.S_IMODE(origin.key_path().stat().st_mode) == 0o600  # readable by this user only
    record = json.loads((run / "origin.json").read_text())
    assert set(record) == {"id", "host", "user", "made", "hmac"}
    (run / "origin.json").write_text(json.dumps({**record, "host": "elsewhere"}))  # edited to look local
    assert not origin.is_mine(run)
    (run / "origin.json").write_text(json.dumps(record))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "someone-else"))  # another user's key
    assert not origin.is_mine(run)
    (run / "origin.json").write_text("{not json")
    assert not origin.is_mine(run)


@pytest.mark.core
def test_a_record_copied_into_another_folder_does_not_vouch_for_it(key_home, tmp_path):
    run = _run_dir(tmp_path / "run")
    origin.stamp(run)
    other = _run_dir(tmp_path / "other")
    shutil.copy(run / "origin.json", other / "origin.json")
    assert origin.is_mine(run) and not origin.is_mine(other)
    moved = tmp_path / "moved"
    run.rename(moved)
    assert not origin.is_mine(moved)  # moved: `sar trust` it again
    (other / "origin.json").unlink()
    (other / "origin.json").mkdir()  # not a file: no record, no hang, no traceback
    assert not origin.is_mine(other)
    (other / "origin.json").rmdir()
    (other / "origin.json").write_text(json.dumps({"hmac": "\u00e9" * 64}))
    assert not origin.is_mine(other)


@pytest.mark.core
def test_a_damaged_key_is_refused_in_one_line_and_a_relative_config_home_is_ignored(
    key_home, tmp_path, monkeypatch
):
    run = _run_dir(tmp_path / "run")
    origin.key_path().parent.mkdir(parents=True)
    origin.key_path().write_text("")  # e.g. another process's half-written key
    with pytest.raises(SarError, match="is not a sar origin key; remove it"):
        origin.stamp(run)
    origin.key_path().unlink()
    origin.stamp(run)  # made afresh, whole
    assert len(bytes.fromhex(origin.key_path().read_text())) == 32
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/config")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert origin.key_path() == tmp_path / "home" / ".config" / "sar" / "origin-key"


@pytest.mark.core
def test_a_silenced_process_does_not_warn(key_home, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(origin, "_SILENT", False)
    origin.silence()  # an evaluation worker: its parent warned
    origin.check_before_unpickling(_run_dir(tmp_path / "downloaded") / "final")
    assert capsys.readouterr().err == ""


@pytest.mark.core
def test_a_foreign_run_warns_once_in_one_line_and_a_run_of_mine_not_at_all(key_home, tmp_path, capsys):
    mine = _run_dir(tmp_path / "mine")
    origin.stamp(mine)
    origin.check_before_unpickling(mine / "final")
    assert capsys.readouterr().err == ""
    foreign = _run_dir(tmp_path / "downloaded")
    origin.check_before_unpickling(foreign / "final")
    origin.check_before_unpickling(foreign / "checkpoint")  # the same run: said once
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"warning: {foreign.resolve()} has no origin record;")
    assert "can execute code" in err[0] and "sar export" in err[0] and "sar trust" in err[0]


@pytest.mark.core
def test_sar_trust_adopts_a_run_and_refuses_a_folder_that_is_not_one(key_home, tmp_path):
    env = {**os.environ, "XDG_CONFIG_HOME": str(key_home)}
    run = _run_dir(tmp_path / "run")
    done = subprocess.run([*SAR, "trust", str(run)], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert origin.is_mine(run)
    bad = subprocess.run([*SAR, "trust", str(tmp_path)], capture_output=True, text=True, env=env)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        f"sar: error: {tmp_path}: not a run directory (no config.yaml); give the folder sar train wrote"
    ]


@pytest.mark.myosuite
@pytest.mark.slow
def test_sar_eval_of_a_run_from_elsewhere_warns_and_of_a_run_made_here_does_not(tmp_path, monkeypatch):
    from sar.agents import AgentConfig
    from sar.runconfig import TrainConfig
    from sar.train import train

    here = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "me")}
    there = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path / "them")}
    with monkeypatch.context() as them:  # the run is made by "them"
        them.setenv("XDG_CONFIG_HOME", there["XDG_CONFIG_HOME"])
        agent = AgentConfig(learning_starts=100, batch_size=32, buffer_size=2000, net_arch=(32, 32))
        made = train(TrainConfig("myoHandReorient8-v0", 200, agent=agent), tmp_path / "theirs")
    assert (made / "origin.json").is_file()
    run = tmp_path / "downloaded"
    shutil.copytree(made, run)

    def evaluate(folder: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
        command = [*SAR, "eval", str(folder), "--episodes", "4", "--workers", "2"]  # split over 2 processes
        return subprocess.run(command, capture_output=True, text=True, env=env)

    theirs = evaluate(made, there)
    assert theirs.returncode == 0, theirs.stderr
    assert "warning:" not in theirs.stderr  # its maker loads it without a word
    mine = evaluate(run, here)
    assert mine.returncode == 0, mine.stderr
    warned = [line for line in mine.stderr.splitlines() if "can execute code" in line]
    assert len(warned) == 1 and "was made by another user or machine" in warned[0]  # not once per worker
    assert "sar export" in warned[0]
    assert "can execute code" in evaluate(run, there).stderr  # a copy is not the run its maker made
    assert subprocess.run([*SAR, "trust", str(run)], capture_output=True, env=here).returncode == 0
    assert "can execute code" not in evaluate(run, here).stderr
