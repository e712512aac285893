"""Checkpoints that survive damage (sar.checkpoints): fallback to the previous good one, refusal when none
is good, a full disk, pickle-free buffers and RNG states read back exactly, and earlier versions' pickled
checkpoints still resuming. Every wait is on an event (a checkpoint written), never on a clock."""

from __future__ import annotations

import errno
import json
import os
import pickle
import random
import resource
import signal
import subprocess
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import sar.callbacks
from sar.agents import Agent, AgentConfig, make_vec_env
from sar.checkpoints import (
    BUFFER,
    CheckpointWriteError,
    buffer_size,
    checkpoint_dirs,
    load_buffer,
    save_buffer,
    select_checkpoint,
    verify,
)
from sar.envs import make_env
from sar.errors import RunInterrupted, SarError
from sar.files import read_table
from sar.runconfig import TrainConfig
from sar.train import checkpoint_step, train

TINY = AgentConfig(learning_starts=100, net_arch=(32, 32), batch_size=64, buffer_size=5000)
ENV = "myoHandReorient8-v0"


def _interrupt_after(monkeypatch, saves: int, before: Callable[[], None] | None = None) -> None:
    """SIGINT the in-process run right after its ``saves``-th periodic checkpoint (``before``: run just
    before that checkpoint is written, e.g. to fill the disk)."""
    save = sar.callbacks.save_checkpoint
    count = {"n": 0}

    def wrapped(*args, **kwargs):
        count["n"] += 1
        if count["n"] == saves and before is not None:
            before()
        save(*args, **kwargs)
        if count["n"] == saves:
            monkeypatch.setattr(sar.callbacks, "save_checkpoint", save)
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(sar.callbacks, "save_checkpoint", wrapped)


def _interrupted_run(tmp_path, monkeypatch, steps=900) -> tuple[TrainConfig, Path]:
    cfg = TrainConfig(ENV, steps, agent=TINY, checkpoint_every=300)
    run = tmp_path / "run"
    _interrupt_after(monkeypatch, 2)  # periodic checkpoints at 300 and 600, then SIGINT (at 600: none)
    with pytest.raises(RunInterrupted):
        train(cfg, run)
    return cfg, run


def _check_finished_cleanly(run: Path, steps: int) -> None:
    assert Agent.load(run / "final", TINY, None).model.num_timesteps == steps
    assert buffer_size(run / "final") == steps
    metric_steps = [int(r["step"]) for r in read_table(run / "metrics.csv")]
    assert metric_steps == sorted(set(metric_steps))  # no step logged twice
    assert [p.name for p in checkpoint_dirs(run)] == ["checkpoint"]  # a finished run keeps the newest only


@pytest.mark.myosuite
@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncate", "delete"])
def test_a_damaged_newest_checkpoint_falls_back_to_the_previous_one(damage, tmp_path, monkeypatch, capsys):
    cfg, run = _interrupted_run(tmp_path, monkeypatch)
    assert [p.name for p in checkpoint_dirs(run)] == ["checkpoint", "checkpoint.1"]
    newest = checkpoint_step(run)
    previous = json.loads((run / "checkpoint.1" / "state.json").read_text())["num_timesteps"]
    assert (previous, newest) == (300, 600)
    model = run / "checkpoint" / "model.zip"
    if damage == "truncate":
        model.write_bytes(model.read_bytes()[: model.stat().st_size // 2])  # a copy cut short
    else:
        model.unlink()
    capsys.readouterr()
    train(cfg, run, resume=True)
    err = capsys.readouterr().err
    why = "model.zip is truncated" if damage == "truncate" else "model.zip is missing"
    assert f"checkpoint: {why}" in err and "resuming from the previous good checkpoint (step 300)" in err
    assert (run / "checkpoint.damaged" / "state.json").is_file()  # kept aside for a look
    _check_finished_cleanly(run, cfg.steps)


@pytest.mark.myosuite
@pytest.mark.slow
def test_no_good_checkpoint_is_refused_naming_each_and_a_full_disk_keeps_the_last(tmp_path, monkeypatch):
    _cfg, run = _interrupted_run(tmp_path, monkeypatch)
    for path in checkpoint_dirs(run):
        (path / BUFFER).write_bytes(b"")
    with pytest.raises(SarError, match=r"no usable checkpoint \(checkpoint: replay_buffer.npz is truncated "
                                       r".*; checkpoint.1: replay_buffer.npz is truncated"):  # fmt: skip
        select_checkpoint(run)
    assert [p.name for p in checkpoint_dirs(run)] == ["checkpoint", "checkpoint.1"]  # nothing removed


@contextmanager
def refusing_writes(base: Path) -> Iterator[tuple[Path, Callable[[], None], Callable[[], None]]]:
    """A directory whose writes can be made to fail: a 64 MB tmpfs the test mounts, filled up with a file
    (ENOSPC); where mounting is not allowed, RLIMIT_FSIZE at 4 KB (EFBIG) in this process."""
    path = base / "small-disk"
    path.mkdir()
    try:
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(path)],
                                 capture_output=True).returncode == 0  # fmt: skip
    except OSError:  # no mount command
        mounted = False
    limits = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.getsignal(signal.SIGXFSZ)

    def fill() -> None:
        if mounted:
            fd = os.open(path / "filler", os.O_WRONLY | os.O_CREAT)  # unbuffered: nothing left to flush
            try:
                while True:
                    os.write(fd, b"\0" * (1 << 16))
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
            finally:
                os.close(fd)
        else:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (4096, limits[1]))

    def free() -> None:
        if mounted:
            (path / "filler").unlink()
        else:
            resource.setrlimit(resource.RLIMIT_FSIZE, limits)
            signal.signal(signal.SIGXFSZ, previous)

    try:
        yield path, fill, free
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, limits)
        signal.signal(signal.SIGXFSZ, previous)
        if mounted:
            subprocess.run(["umount", "-l", str(path)], check=False)


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_checkpoint_that_cannot_be_written_stops_the_run_and_leaves_the_last_one(tmp_path, monkeypatch):
    with refusing_writes(tmp_path) as (disk, fill, free):
        cfg = TrainConfig(ENV, 900, agent=TINY, checkpoint_every=300)
        run = disk / "run"
        _interrupt_after(monkeypatch, 2, before=fill)  # the disk fills just before the checkpoint at 600
        with pytest.raises(CheckpointWriteError) as caught:
            train(cfg, run)
        message = str(caught.value)
        assert "\n" not in message and "could not write the checkpoint at step 600" in message
        assert "the checkpoint at step 300 is intact" in message and "--resume" in message
        assert checkpoint_step(run) == 300 and verify(run / "checkpoint") is None
        assert not (run / "checkpoint.tmp").exists()
        free()
        train(cfg, run, resume=True)
        _check_finished_cleanly(run, cfg.steps)


def _echo_agent(cfg=TINY):
    from conftest import EchoEnv

    return Agent.create(cfg, make_vec_env([lambda: EchoEnv(dim=3)], cfg), seed=0)


def test_a_buffer_read_back_gives_the_same_sampled_batch(tmp_path):
    import torch

    agent = _echo_agent()
    agent.model.learn(300)
    buffer = agent.model.replay_buffer
    save_buffer(buffer, tmp_path / BUFFER)
    other = _echo_agent()
    load_buffer(other.model.replay_buffer, tmp_path / BUFFER)

    def batch(b):
        np.random.seed(7)  # noqa: NPY002 (SB3 samples indices from the global stream)
        torch.manual_seed(7)
        s = b.sample(64)
        return [t.numpy() for t in (s.observations, s.actions, s.next_observations, s.rewards, s.dones)]

    for a, b in zip(batch(buffer), batch(other.model.replay_buffer), strict=True):
        np.testing.assert_array_equal(a, b)
    assert (other.model.replay_buffer.pos, other.model.replay_buffer.full) == (buffer.pos, buffer.full)
    with np.load(tmp_path / BUFFER, allow_pickle=False) as data:  # plain arrays: no pickle needed
        assert {"observations", "actions", "rewards", "dones"} <= set(data.files)


@pytest.mark.myosuite
@pytest.mark.slow
def test_a_checkpoint_of_an_earlier_version_with_pickles_still_resumes(tmp_path, monkeypatch, capsys):
    import torch

    cfg, run = _interrupted_run(tmp_path, monkeypatch)
    ckpt = run / "checkpoint"
    venv = make_vec_env([lambda: make_env(ENV)], TINY)
    agent = Agent.load(ckpt, TINY, venv)
    agent.model.save_replay_buffer(ckpt / "replay_buffer.pkl")  # what sar wrote before this version
    legacy_rng = {
        "torch": torch.get_rng_state(), "cuda": None, "numpy": np.random.get_state(),  # noqa: NPY002
        "python": random.getstate(),
        "action_spaces": [s.np_random.bit_generator.state for s in
                          [agent.model.action_space, *[e.action_space for e in venv.unwrapped.envs]]],
    }  # fmt: skip
    (ckpt / "rng.pkl").write_bytes(pickle.dumps(legacy_rng))
    for name in (BUFFER, "rng.json", "manifest.json"):
        (ckpt / name).unlink()
    for older in checkpoint_dirs(run)[1:]:
        os.rename(older, run / "old-format-removed")
    capsys.readouterr()
    train(cfg, run, resume=True)
    err = capsys.readouterr().err
    assert "replay_buffer.pkl is a pickle" in err and "can execute code" in err
    _check_finished_cleanly(run, cfg.steps)
    assert not (run / "checkpoint" / "replay_buffer.pkl").exists()  # rewritten without pickles
