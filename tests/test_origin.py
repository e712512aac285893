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

    def evaluate(env: dict[str, str]) -> subprocess.CompletedProcess:
        command = [*SAR, "eval", str(run), "--episodes", "4", "--workers", "2"]  # split over 2 processes
        return subprocess.run(command, capture_output=True, text=True, env=env)

    theirs = evaluate(there)
    assert theirs.returncode == 0, theirs.stderr
    assert "warning:" not in theirs.stderr  # its maker loads it without a word
    mine = evaluate(here)
    assert mine.returncode == 0, mine.stderr
    warned = [line for line in mine.stderr.splitlines() if "can execute code" in line]
    assert len(warned) == 1 and "was made by another user or machine" in warned[0]  # not once per worker
    assert "sar export" in warned[0]
    assert subprocess.run([*SAR, "trust", str(run)], capture_output=True, env=here).returncode == 0
    assert "can execute code" not in evaluate(here).stderr
