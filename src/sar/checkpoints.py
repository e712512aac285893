"""Checkpoints that survive damage: the last K kept, each verified by a manifest, none holding a pickle.

A checkpoint is a directory: SB3's ``model.zip`` (weights, optimisers, step counter), ``obs_norm.npz``,
``replay_buffer.npz`` (the buffer's arrays), ``rng.json`` (generator states), ``state.json`` and, written
last, ``manifest.json`` (every file's size and SHA-256). The newest is ``checkpoint/``, older ones
``checkpoint.1/`` ... ``checkpoint.{K-1}/`` (K = :data:`KEEP`; the way Orbax and Lightning keep the last
few). A resume verifies the newest; a missing, truncated or altered file (or, for checkpoints written before
manifests, one that does not read) is named in one line and the run resumes from the next good one, losing
at most K checkpoint intervals; only when none is good does it refuse, naming what it found. A write that
fails (disk full, permissions) leaves the checkpoints on disk as they were and stops the run with one
line; resuming with space continues.

Checkpoints of earlier versions (``replay_buffer.pkl``, ``rng.pkl``) still resume, with a one-line
warning that loading a pickle can execute code; the next checkpoint is written without pickles.
"""

from __future__ import annotations

import base64
import functools
import json
import random
import re
import shutil
import sys
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sar._npz import read_npz, write_npz
from sar.errors import SarError
from sar.files import file_sha256, write_json_atomically

if TYPE_CHECKING:
    from sar.agents import Agent
    from sar.runconfig import TrainConfig

KEEP = 2
"""Complete checkpoints kept (the newest and the one before)."""
NEWEST = "checkpoint"
MANIFEST = "manifest.json"
DAMAGED = "checkpoint.damaged"
"""Where a checkpoint that failed verification is moved (the latest such one), for a look."""
BUFFER = "replay_buffer.npz"
LEGACY_BUFFER = "replay_buffer.pkl"
RNG = "rng.json"
LEGACY_RNG = "rng.pkl"
BUFFER_KIND = "sar-replay-buffer"
BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


class CheckpointWriteError(SarError):
    """A checkpoint could not be written; the ones on disk are untouched."""


# ----------------------------------------------------------------------------------------- the directories
def checkpoint_dirs(run_dir: Path) -> list[Path]:
    """The run's complete-or-not checkpoint directories, newest first: checkpoint, checkpoint.1, ..."""
    run_dir = Path(run_dir)
    numbered = []
    for path in run_dir.glob(f"{NEWEST}.*"):
        match = re.fullmatch(rf"{NEWEST}\.(\d+)", path.name)
        if match and path.is_dir():
            numbered.append((int(match.group(1)), path))
    newest = [run_dir / NEWEST] if (run_dir / NEWEST).is_dir() else []
    return newest + [p for _, p in sorted(numbered)]


def _compact(run_dir: Path) -> None:
    """Renumber checkpoint.i directories 1, 2, ... in order (after one was promoted or removed)."""
    older = [p for p in checkpoint_dirs(run_dir) if p.name != NEWEST]
    for i, path in enumerate(older, start=1):
        target = run_dir / f"{NEWEST}.{i}"
        if path != target:
            path.rename(target)


def _is_complete(path: Path) -> bool:
    """Written to the end: its manifest is there (or, for an earlier version's checkpoint, which wrote
    ``rng.pkl`` and then ``state.json`` last, its state.json)."""
    if (path / MANIFEST).is_file():
        return True
    return (path / "state.json").is_file() and not (path / RNG).is_file()


def recover_checkpoint(run_dir: Path) -> None:
    """After a kill between the renames of :func:`save_checkpoint` there is no ``checkpoint/``: put the
    newest complete one back (the written one, else the one it was to replace)."""
    run_dir = Path(run_dir)
    if (run_dir / NEWEST).exists():
        return
    for candidate in (run_dir / f"{NEWEST}.tmp", run_dir / f"{NEWEST}.old", *checkpoint_dirs(run_dir)):
        if candidate.is_dir() and _is_complete(candidate):
            candidate.rename(run_dir / NEWEST)
            _compact(run_dir)
            return


def checkpoint_step(run_dir: Path) -> int | None:
    """Samples done at the newest checkpoint of ``run_dir``, or None."""
    state = Path(run_dir) / NEWEST / "state.json"
    return int(json.loads(state.read_text())["num_timesteps"]) if state.is_file() else None


# ---------------------------------------------------------------------------------------------- writing
def write_manifest(directory: Path) -> Path:
    """``manifest.json``: every file of ``directory`` with its size and SHA-256 (written last)."""
    files = {
        p.name: {"bytes": p.stat().st_size, "sha256": file_sha256(p)}
        for p in sorted(directory.iterdir())
        if p.is_file() and p.name != MANIFEST
    }
    return write_json_atomically(directory / MANIFEST, {"files": files}, indent=1)


def save_checkpoint(
    run_dir: Path, agent: Agent, config: TrainConfig, clock: Any = None, *, keep: int = KEEP
) -> None:
    """Write a checkpoint into ``checkpoint.tmp``, then rotate it in as the newest, keeping ``keep``. Not
    when the newest is at this step already (a stop right after a periodic checkpoint): a second copy of
    one state would push out the previous, different one."""
    run_dir = Path(run_dir)
    tmp = run_dir / f"{NEWEST}.tmp"
    step = int(agent.model.num_timesteps)
    if checkpoint_step(run_dir) == step:
        return
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        agent.save(tmp, replay_buffer=config.keep_replay_buffer)  # replay_buffer.npz: save_buffer
        write_json_atomically(tmp / RNG, rng_state(agent))
        state = {
            "num_timesteps": step,
            "elapsed_s": round(clock.elapsed(), 1) if clock else 0.0,
            "eval_s": round(clock.eval_s, 3) if clock else 0.0,
        }
        write_json_atomically(tmp / "state.json", state)
        write_manifest(tmp)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        before = checkpoint_step(run_dir)
        kept = f"the checkpoint at step {before} is intact" if before is not None else "no earlier checkpoint"
        raise CheckpointWriteError(
            f"{run_dir}: could not write the checkpoint at step {step} ({exc.strerror or exc}); {kept}: "
            "free space (or fix permissions), then resume with --resume"
        ) from exc
    _rotate(run_dir, tmp, keep)


def _rotate(run_dir: Path, tmp: Path, keep: int) -> None:
    """checkpoint.{keep-1} goes, every other moves one older, tmp becomes the newest. A kill in between
    leaves either ``checkpoint/`` or complete candidates that :func:`recover_checkpoint` puts back."""
    existing = checkpoint_dirs(run_dir)
    for path in existing[max(keep - 1, 0) :]:
        shutil.rmtree(path)
    for i, path in reversed(list(enumerate(existing[: max(keep - 1, 0)], start=1))):
        path.rename(run_dir / f"{NEWEST}.{i}")
    tmp.rename(run_dir / NEWEST)


def prune_finished(run_dir: Path) -> None:
    """A finished run keeps only its newest checkpoint (``final/`` links its replay buffer, and ``sar eval
    --checkpoint`` reads it): the older ones were there to resume from. A damaged one stays for a look."""
    run_dir = Path(run_dir)
    for path in [*checkpoint_dirs(run_dir)[1:], run_dir / f"{NEWEST}.tmp"]:
        if path.is_dir():
            shutil.rmtree(path)


# ------------------------------------------------------------------------------------- verifying, choosing
def verify(directory: Path) -> str | None:
    """What is wrong with a checkpoint directory, in a few words, or None when it is good."""
    if not directory.is_dir():
        return "missing"
    manifest = directory / MANIFEST
    if manifest.is_file():
        try:
            files = json.loads(manifest.read_text())["files"]
        except (ValueError, KeyError, TypeError):
            return f"{MANIFEST} is unreadable"
        for name, want in files.items():
            path = directory / name
            if not path.is_file():
                return f"{name} is missing"
            size = path.stat().st_size
            if size != want["bytes"]:
                how = "truncated" if size < want["bytes"] else "longer than written"
                return f"{name} is {how} ({size:,} of {want['bytes']:,} bytes)"
            if file_sha256(path) != want["sha256"]:
                return f"{name} does not match its SHA-256 in {MANIFEST}"
        return None
    # written before manifests: check that its files read
    if not (directory / "state.json").is_file():
        return "incomplete (no state.json)"
    try:
        json.loads((directory / "state.json").read_text())["num_timesteps"]
    except (ValueError, KeyError, TypeError):
        return "state.json is unreadable"
    for name in ("model.zip", "obs_norm.npz", BUFFER):
        path = directory / name
        if name == BUFFER and not path.exists():
            continue
        if not path.is_file():
            return f"{name} is missing"
        try:
            with zipfile.ZipFile(path) as archive:
                bad = archive.testzip()
        except (zipfile.BadZipFile, OSError) as exc:
            return f"{name} is not a readable archive ({exc})"
        if bad is not None:
            return f"{name} has a damaged member {bad}"
    return None


def select_checkpoint(run_dir: Path) -> int | None:
    """Make the newest good checkpoint ``checkpoint/`` and return its step (None: the run has none).

    Damaged newer ones are named on stderr in one line each and moved aside (the newest of them to
    ``checkpoint.damaged/``). Raises SarError when checkpoints exist and none is good.
    """
    run_dir = Path(run_dir)
    recover_checkpoint(run_dir)
    found = []
    for path in checkpoint_dirs(run_dir):
        problem = verify(path)
        if problem is None:
            if found:
                _set_aside([p for p, _ in found], run_dir)
                path.rename(run_dir / NEWEST)
                _compact(run_dir)
                step = checkpoint_step(run_dir)
                for bad, why in found:
                    print(
                        f"warning: {bad}: {why}; resuming from the previous good checkpoint (step {step})",
                        file=sys.stderr,
                    )
            return checkpoint_step(run_dir)
        found.append((path, problem))
    if found:
        names = "; ".join(f"{p.name}: {why}" for p, why in found)
        raise SarError(
            f"{run_dir}: no usable checkpoint ({names}); start the run again in a new --out (or delete "
            "the checkpoint directories to restart it here)"
        )
    return None


def _set_aside(damaged: list[Path], run_dir: Path) -> None:
    target = run_dir / DAMAGED
    if target.exists():
        shutil.rmtree(target)
    damaged[0].rename(target)
    for path in damaged[1:]:
        shutil.rmtree(path)


# ------------------------------------------------------------------------------------- the replay buffer
def save_buffer(buffer: Any, path: Path) -> Path:
    """An SB3 ``ReplayBuffer``'s filled part as plain arrays (no pickle)."""
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {
        name: np.ascontiguousarray(getattr(buffer, name)[:filled])
        for name in BUFFER_ARRAYS
        if getattr(buffer, name, None) is not None
    }
    header = {
        "kind": BUFFER_KIND,
        "format_version": 1,
        "class": type(buffer).__name__,
        "buffer_size": int(buffer.buffer_size),
        "n_envs": int(buffer.n_envs),
        "pos": int(buffer.pos),
        "full": bool(buffer.full),
    }
    return write_npz(path, header, arrays)


def load_buffer(buffer: Any, path: Path) -> None:
    """Put what :func:`save_buffer` wrote into ``buffer`` (of the same size and envs)."""
    header, arrays = read_npz(path, kind=BUFFER_KIND, max_version=1, required=("observations", "actions"))
    if (header["buffer_size"], header["n_envs"]) != (buffer.buffer_size, buffer.n_envs):
        raise SarError(
            f"{path}: a buffer of {header['buffer_size']} x {header['n_envs']} envs cannot fill one of "
            f"{buffer.buffer_size} x {buffer.n_envs}"
        )
    for name, values in arrays.items():
        target = getattr(buffer, name)
        if target.shape[1:] != values.shape[1:]:
            raise SarError(f"{path}: {name} has shape {values.shape[1:]}, the buffer {target.shape[1:]}")
        target[: len(values)] = values
    buffer.pos, buffer.full = int(header["pos"]), bool(header["full"])


def buffer_size(directory: Path) -> int:
    """Transitions stored in a saved buffer (either format): SB3's ``size()`` (per env) times the envs."""
    path = Path(directory) / BUFFER
    if path.is_file():
        header, _ = read_npz(path, kind=BUFFER_KIND, max_version=1, required=())
        return (header["buffer_size"] if header["full"] else header["pos"]) * header["n_envs"]
    from stable_baselines3.common.save_util import load_from_pkl

    warn_pickle(Path(directory) / LEGACY_BUFFER)
    buffer = load_from_pkl(Path(directory) / LEGACY_BUFFER)
    return buffer.size() * buffer.n_envs


def load_saved_buffer(model: Any, directory: Path) -> bool:
    """Fill ``model``'s replay buffer from ``directory`` (npz, or an earlier version's pickle); False if
    it holds none."""
    directory = Path(directory)
    if (directory / BUFFER).is_file():
        load_buffer(model.replay_buffer, directory / BUFFER)
        return True
    if (directory / LEGACY_BUFFER).is_file():
        warn_pickle(directory / LEGACY_BUFFER)
        model.load_replay_buffer(directory / LEGACY_BUFFER)
        return True
    return False


# ---------------------------------------------------------------------------------------------- RNG states
def _tensor_b64(tensor: Any) -> str:
    return base64.b64encode(tensor.numpy().tobytes()).decode()


def _b64_tensor(text: str) -> Any:
    import torch

    return torch.frombuffer(bytearray(base64.b64decode(text)), dtype=torch.uint8)


def _spaces(agent: Agent) -> list[Any]:
    venv = agent.model.get_env()
    return [agent.model.action_space, *[env.action_space for env in venv.unwrapped.envs]]


def rng_state(agent: Agent) -> dict[str, Any]:
    """The torch, numpy, python and action-space RNG states of a training agent, as JSON values."""
    import torch

    name, keys, pos, has_gauss, gauss = np.random.get_state()  # noqa: NPY002 (SB3, gymnasium draw from it)
    version, internal, gauss_next = random.getstate()
    return {
        "torch": _tensor_b64(torch.get_rng_state()),
        "cuda": [_tensor_b64(s) for s in torch.cuda.get_rng_state_all()]
        if torch.cuda.is_available()
        else None,
        "numpy": [name, keys.tolist(), int(pos), int(has_gauss), float(gauss)],
        "python": [version, list(internal), gauss_next],
        "action_spaces": [space.np_random.bit_generator.state for space in _spaces(agent)],
    }


def restore_rng_state(agent: Agent, directory: Path) -> None:
    """Put back what :func:`rng_state` saved (``rng.json``; an earlier version's ``rng.pkl``; or nothing,
    for checkpoints older than RNG saving)."""
    import torch

    directory = Path(directory)
    if (directory / RNG).is_file():
        state = json.loads((directory / RNG).read_text())
        name, keys, pos, has_gauss, gauss = state["numpy"]
        version, internal, gauss_next = state["python"]
        state = {
            **state,
            "torch": _b64_tensor(state["torch"]),
            "cuda": None if state.get("cuda") is None else [_b64_tensor(t) for t in state["cuda"]],
            "numpy": (name, np.array(keys, dtype=np.uint32), pos, has_gauss, gauss),
            "python": (version, tuple(internal), gauss_next),
        }
    elif (directory / LEGACY_RNG).is_file():
        import pickle

        warn_pickle(directory / LEGACY_RNG)
        with (directory / LEGACY_RNG).open("rb") as f:
            state = pickle.load(f)  # an earlier sar's checkpoint (warned above)
    else:
        return
    torch.set_rng_state(state["torch"])
    if state.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])
    for space, saved in zip(_spaces(agent), state["action_spaces"], strict=True):
        space.np_random.bit_generator.state = saved


@functools.cache
def warn_pickle(path: Path) -> None:
    """One line per pickle file loaded: it can execute code."""
    print(
        f"warning: {path} is a pickle (written by an earlier sar); loading it can execute code, so load "
        "only runs you made; new checkpoints are written without pickles, and `sar export` writes a "
        "pickle-free policy file to share",
        file=sys.stderr,
    )
