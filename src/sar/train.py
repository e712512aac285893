"""One training loop for every method: a run is a directory that can be killed and resumed.

Methods (paper, Sec. "Baselines"): ``play`` / ``e2e`` train a fresh policy on the env; ``sar`` trains a fresh
policy through :class:`~sar.wrappers.SynergyActionWrapper`; ``curr`` continues a finished run's policy (its
weights, normaliser and replay buffer) on the env. All share :class:`~sar.agents.AgentConfig`, so the
methods differ only in the wrapper and the starting weights.

A run directory holds ``config.yaml`` (enough to repeat the run), ``checkpoint/`` (model with its
optimisers and step counter, normaliser, replay buffer, RNG states), ``metrics.csv``, TensorBoard event
files in ``tb/`` (``train/`` scalars from here and SB3's ``train/`` losses; ``eval/`` from :mod:`sar.runs`)
and, when finished, ``final/`` and ``done.json``. Checkpoints are written every ``checkpoint_every``
samples and when SIGINT or SIGTERM stops the run; after kill -9 at most ``checkpoint_every`` samples are
repeated on resume. A resume restores the torch, numpy, python and action-space RNG states of the
checkpoint; the envs start fresh episodes (a MuJoCo state mid-episode is not saved), so a resumed run is not
bit-identical to an uninterrupted one.

``curr`` starts its step counter, and with it the linear learning-rate schedule, at 0: the play run ended at
a rate near 0, and every method then gets the same fresh schedule over its own samples (as the MyoSuite
tutorial does by calling ``learn`` again on the loaded model).
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
import pickle
import random
import shutil
import signal
import sys
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm.auto import tqdm

from sar.agents import Agent, AgentConfig, make_vec_env
from sar.envs import make_env
from sar.synergies import SynergyBasis, as_enum
from sar.tasks import task_for_env
from sar.wrappers import SynergyActionWrapper, check_phi


class Method(StrEnum):
    """How the policy starts and what it acts on."""

    PLAY = "play"
    """A fresh policy on the env (the play phase)."""
    E2E = "e2e"
    """A fresh policy on the target env for the whole budget (RL-E2E)."""
    SAR = "sar"
    """A fresh policy acting through a synergy basis (SAR-RL)."""
    CURR = "curr"
    """The play run's policy, normaliser and replay buffer, trained on (RL+Curr)."""


BOOKKEEPING = ("checkpoint_every", "eval_every", "eval_episodes", "log_every_episodes")
"""TrainConfig fields that change what a run records, not what it learns."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything one run needs; written to ``config.yaml`` so that the file alone repeats the run."""

    env_id: str
    """Gymnasium id of the env trained on."""
    steps: int
    """Samples (env steps summed over envs) of this run."""
    method: Method = Method.PLAY
    seed: int = 0
    agent: AgentConfig = field(default_factory=AgentConfig)
    synergies: str | None = None
    """Synergy basis (.npz) for method 'sar'."""
    phi: float = 0.66
    """Weight of SAR in the blend for method 'sar' (hand 0.66, legs 1)."""
    decoding: str | None = None
    """Override the basis' decoding ('inverse' or 'direct') for method 'sar'."""
    init_from: str | None = None
    """Finished run directory whose policy method 'curr' continues."""
    checkpoint_every: int = 10_000
    """Samples between checkpoints (the most a kill -9 can lose)."""
    keep_replay_buffer: bool = True
    """Save the replay buffer in checkpoints (and, for 'curr', start from the play run's)."""
    eval_every: int = 0
    """Samples between evaluations during training (deterministic policy, ``eval_episodes`` episodes, the
    same episode set each time) into ``evals.csv`` and TensorBoard ``eval/``; 0: none."""
    eval_episodes: int = 20
    log_every_episodes: int = 20
    """metrics.csv gets a row (means over the last 100 episodes) after every this many finished episodes."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", as_enum(Method, self.method, "method"))
        if isinstance(self.agent, dict):
            object.__setattr__(self, "agent", AgentConfig(**self.agent))
        if self.steps < 1 or self.checkpoint_every < 1:
            raise ValueError("steps and checkpoint_every must be positive")
        if self.eval_every < 0 or self.eval_episodes < 1 or self.log_every_episodes < 1:
            raise ValueError(
                "eval_every must be >= 0 (0: no evaluation during training); eval_episodes and "
                "log_every_episodes >= 1"
            )
        check_phi(self.phi)
        if self.method is Method.SAR and not self.synergies:
            raise ValueError("method 'sar' needs a synergy basis (synergies: path/to/synergies.npz)")
        if self.method is Method.CURR and not self.init_from:
            raise ValueError("method 'curr' needs init_from: the finished play run to continue")

    def same_learning(self, other: TrainConfig) -> bool:
        """Equal but for :data:`BOOKKEEPING` (how often the run logs, checkpoints and evaluates): a run may
        be resumed with those changed, and its config.yaml then records the new values."""
        keep = {k: getattr(other, k) for k in BOOKKEEPING}
        return replace(self, **keep) == other

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["method"] = self.method.value
        data["agent"] = self.agent.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown config keys {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
        agent = data.get("agent") or {}
        agent_known = {f.name for f in fields(AgentConfig)}
        if set(agent) - agent_known:
            raise ValueError(f"unknown agent keys {', '.join(sorted(set(agent) - agent_known))}")
        return cls(**{**data, "agent": AgentConfig(**agent)})

    def save(self, path: Path) -> Path:
        path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        return path

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"{path}: no such config file")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not valid YAML ({exc})") from exc
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping of config keys")
        return cls.from_dict(data)


def _env_factory(config: TrainConfig, basis: SynergyBasis | None, rank: int):
    def make():
        env = make_env(config.env_id)
        if basis is not None:
            env = SynergyActionWrapper(env, basis, config.phi, decoding=config.decoding)
        env.action_space.seed(config.seed + rank)
        return env

    return make


def _check_sar_basis(config: TrainConfig) -> SynergyBasis | None:
    """Load the basis and check it fits the env before any training starts."""
    if config.method is not Method.SAR:
        return None
    basis = SynergyBasis.load(config.synergies)  # type: ignore[arg-type]
    probe = make_env(config.env_id)
    try:
        SynergyActionWrapper(probe, basis, config.phi, decoding=config.decoding)
    finally:
        probe.close()
    return basis


class RunInterrupted(Exception):
    """SIGINT or SIGTERM stopped a run after it wrote its checkpoint."""


class _Stop:
    """SIGINT / SIGTERM set a flag; the training callback stops at the next env step."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        self.requested = True

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


METRICS_COLUMNS = ("step", "episodes", "train/return", "train/success_any", "train/sps", "time/train_s")
CONTRIBUTIONS = "contributions.csv"
"""SAR-RL runs with evaluations during training: per evaluation, each synergy's share of mean |a_N|."""
EVAL_COLUMNS = (
    "step",
    "time/train_s",
    "eval/success_any",
    "eval/success_final",
    "eval/return",
    "eval/distance_m",
    "eval/episodes",
    "eval/unstable_episodes",
)


class _Clock:
    """Wall-clock seconds of a run summed over its resumes (kept in the checkpoint's state.json), and the
    part of them spent on evaluations during training (which ``time/train_s`` leaves out)."""

    def __init__(self, before: float, eval_before: float = 0.0) -> None:
        self.before = before
        self.start = time.monotonic()
        self.eval_s = eval_before

    def elapsed(self) -> float:
        return self.before + time.monotonic() - self.start

    def training(self) -> float:
        return self.elapsed() - self.eval_s


def _append_csv(path: Path, columns: tuple[str, ...]) -> tuple[Any, csv.DictWriter]:
    """Open ``path`` for appending rows; a file from an older version keeps its own header (and the rows
    it lacks columns for are written without them)."""
    new = not path.is_file() or path.stat().st_size == 0
    header = list(columns)
    if not new:
        with path.open(newline="") as f:
            header = next(csv.reader(f))
    handle = open(path, "a", newline="")  # closed at training end
    writer = csv.DictWriter(handle, fieldnames=header, extrasaction="ignore")
    if new:
        writer.writeheader()
    return handle, writer


class _Evaluator:
    """Evaluations during training: every ``eval_every`` samples, on a separate env wrapped like the
    training envs, with the training normaliser frozen: the learning curves of the paper's figures."""

    def __init__(self, run_dir: Path, config: TrainConfig, agent: Agent, clock: _Clock) -> None:
        self.config, self.agent, self.clock, self.run_dir = config, agent, clock, run_dir
        rows = read_table(run_dir / "evals.csv")
        self.last = int(rows[-1]["step"]) if rows else -1
        metric = task_for_env(config.env_id).metric
        self.key = f"eval/{metric.column}"
        self.latest: float | None = float(rows[-1][self.key]) if rows else None
        self.file, self.writer = _append_csv(run_dir / "evals.csv", EVAL_COLUMNS)
        self.env = None

    def maybe(self, step: int, tb: Any, *, final: bool = False) -> None:
        every = self.config.eval_every
        due = self.last < 0 or step // every > self.last // every  # at 0 and on each multiple of `every`
        if not (due or (final and step > self.last)):
            return
        from sar.evaluate import evaluate

        if self.env is None:
            self.env = _env_factory(self.config, _check_sar_basis(self.config), rank=10_000)()
        start = time.monotonic()
        wrapper = _synergy_wrapper(self.env)
        if wrapper is not None:
            wrapper.take_usage()
        result = evaluate(
            self.agent.policy(deterministic=True),
            self.env,
            self.config.eval_episodes,
            seed=10_000 + self.config.seed,
        )
        self.clock.eval_s += time.monotonic() - start
        if wrapper is not None:
            self._write_usage(step, wrapper.take_usage())
        summary = result.summary()
        self.writer.writerow({"step": step, "time/train_s": round(self.clock.training(), 2), **summary})
        self.file.flush()
        if tb is not None:
            for key in ("eval/success_any", "eval/success_final", "eval/return", "eval/distance_m"):
                tb.add_scalar(key, summary[key], step)
        self.last = step
        self.latest = float(summary[self.key])

    def _write_usage(self, step: int, usage: np.ndarray | None) -> None:
        """contributions.csv: each synergy's share of the mean |a_N| over this evaluation's steps."""
        if usage is None:
            return
        share = usage / usage.sum() if usage.sum() > 0 else usage
        path = self.run_dir / CONTRIBUTIONS
        new = not path.is_file()
        with path.open("a") as f:
            if new:
                f.write(",".join(["step", *[f"synergy_{k + 1}" for k in range(share.size)]]) + "\n")
            f.write(",".join([str(step), *[f"{v:.5f}" for v in share]]) + "\n")

    def close(self) -> None:
        self.file.close()
        if self.env is not None:
            self.env.close()


def _synergy_wrapper(env: Any) -> SynergyActionWrapper | None:
    while env is not None:
        if isinstance(env, SynergyActionWrapper):
            return env
        env = getattr(env, "env", None)
    return None


def _clock_before(run_dir: Path) -> _Clock:
    """A clock that goes on from the last checkpoint's seconds (all, and those spent evaluating)."""
    state = run_dir / "checkpoint" / "state.json"
    eval_s = float(json.loads(state.read_text()).get("eval_s", 0.0)) if state.is_file() else 0.0
    return _Clock(_elapsed_before(run_dir), eval_s)


def _elapsed_before(run_dir: Path) -> float:
    """Seconds spent before the last checkpoint; for checkpoints without the field, estimated from the last
    metrics row (its steps/s covers one process from step 0, which is what such runs had)."""
    state = run_dir / "checkpoint" / "state.json"
    if not state.is_file():
        return 0.0
    data = json.loads(state.read_text())
    if "elapsed_s" in data:
        return float(data["elapsed_s"])
    rows = read_table(run_dir / "metrics.csv")
    if not rows:
        return 0.0
    step, sps = float(rows[-1]["step"]), float(rows[-1]["train/sps"])
    return min(step, data["num_timesteps"]) / sps if sps > 0 else 0.0


def read_table(path: Path) -> list[dict[str, str]]:
    """The rows of a run's metrics.csv or evals.csv as dicts ([] when the file does not exist yet)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _callback(run_dir: Path, config: TrainConfig, agent: Agent, stop: _Stop, clock: _Clock):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        """Episode metrics to metrics.csv, checkpoints every K samples, a progress bar, and stop on signal."""

        def _on_training_start(self) -> None:
            self.returns: deque[float] = deque(maxlen=100)
            self.solved: deque[float] = deque(maxlen=100)
            self.current = np.zeros(config.agent.n_envs)
            self.any_solved = np.zeros(config.agent.n_envs, dtype=bool)
            self.episodes = 0
            self.next_row, self.rows_at = config.log_every_episodes, 0
            self.last_ckpt = self.num_timesteps
            self.t0, self.n0 = clock.training(), self.num_timesteps
            self.csv_file, self.writer = _append_csv(run_dir / "metrics.csv", METRICS_COLUMNS)
            self.evals = _Evaluator(run_dir, config, agent, clock) if config.eval_every else None
            # after kill -9, points past the checkpoint at N are dropped and written again (those at N were
            # written before it)
            self.tb = tensorboard_writer(
                run_dir, purge_step=self.num_timesteps + 1 if self.num_timesteps else None
            )
            self.bar = tqdm(
                total=config.steps,
                initial=self.num_timesteps,
                unit="step",
                desc=config.method.value,
                mininterval=0.5 if sys.stderr.isatty() else 30.0,  # logs of nohup runs stay short
            )

        def _on_step(self) -> bool:
            rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
            self.current += rewards
            self.any_solved |= np.array([bool(i.get("solved", False)) for i in infos])
            for k in np.nonzero(dones)[0]:
                self.returns.append(float(self.current[k]))
                self.solved.append(float(self.any_solved[k]))
                self.current[k], self.any_solved[k] = 0.0, False
                self.episodes += 1
            if self.episodes >= self.next_row:  # several envs can finish at once: ">=", not "=="
                self._write_row()
            self.bar.update(self.num_timesteps - self.bar.n)
            if stop.requested:
                # SB3 stores this step's transition only if we return True: don't count what isn't stored.
                self.model.num_timesteps -= config.agent.n_envs
                return False
            return True

        def _write_row(self) -> None:
            self.next_row = self.episodes + config.log_every_episodes
            self.rows_at = self.episodes
            sps = (self.num_timesteps - self.n0) / max(clock.training() - self.t0, 1e-9)
            row = {
                "step": self.num_timesteps,
                "episodes": self.episodes,
                "train/return": float(np.mean(self.returns)),
                "train/success_any": float(np.mean(self.solved)),
                "train/sps": sps,
                "time/train_s": round(clock.training(), 2),
            }
            self.writer.writerow(row)
            self.csv_file.flush()
            if self.tb is not None:
                for key in ("train/return", "train/success_any", "train/sps"):
                    self.tb.add_scalar(key, row[key], self.num_timesteps)
            shown = {"ret": f"{row['train/return']:.1f}"}
            if task_for_env(config.env_id).metric.is_success:  # legs' `solved` is not success
                shown["success"] = f"{row['train/success_any']:.2f}"
            if self.evals is not None and self.evals.latest is not None:
                shown["eval"] = f"{self.evals.latest:.2f}"
            self.bar.set_postfix(shown, refresh=False)

        def _on_rollout_start(self) -> None:
            # After the last rollout's transitions are stored and its gradient steps done: buffer, weights
            # and step counter agree.
            if self.evals is not None:
                self.evals.maybe(self.num_timesteps, self.tb)
            if self.num_timesteps - self.last_ckpt >= config.checkpoint_every:
                save_checkpoint(run_dir, agent, config, clock)
                self.last_ckpt = self.num_timesteps

        def _on_training_end(self) -> None:
            if self.episodes > self.rows_at:  # the episodes since the last row: one final row
                self._write_row()
            if self.evals is not None:
                # a stop before the end should be quick (the resumed run evaluates later); at the end, not
                # evaluating now would lose the final point, since a resume then has nothing left to train
                if not stop.requested or self.num_timesteps >= config.steps:
                    self.evals.maybe(self.num_timesteps, self.tb, final=True)
                self.evals.close()
            self.bar.close()
            self.csv_file.close()
            if self.tb is not None:
                self.tb.close()

    return Progress()


def write_json_atomically(path: Path, data: Any, indent: int | None = None) -> Path:
    """Write JSON to ``path`` via a temporary file and a rename: a kill leaves the old file or none."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=indent))
    os.replace(tmp, path)
    return path


def tensorboard_writer(run_dir: Path, purge_step: int | None = None) -> Any:
    """A SummaryWriter on ``run_dir/tb``, or None when tensorboard is not installed."""
    if not _has_tensorboard():
        return None
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(run_dir / "tb"), purge_step=purge_step)


def _log_losses_to_tensorboard(agent: Agent, run_dir: Path) -> None:
    """SB3's own scalars (train/actor_loss, train/critic_loss, train/ent_coef, ...) into ``run_dir/tb``."""
    if not _has_tensorboard():
        return
    from stable_baselines3.common.logger import configure

    agent.model.set_logger(configure(str(run_dir / "tb"), ["tensorboard"]))


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _rng_state(agent: Agent) -> dict[str, Any]:
    import torch

    venv = agent.model.get_env()
    spaces = [agent.model.action_space, *[env.action_space for env in venv.unwrapped.envs]]
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        "numpy": np.random.get_state(),  # noqa: NPY002 (SB3 and gymnasium may draw from it)
        "python": random.getstate(),
        "action_spaces": [space.np_random.bit_generator.state for space in spaces],
    }


def _restore_rng_state(agent: Agent, path: Path) -> None:
    """Put back what :func:`_rng_state` saved (checkpoints written before RNG saving have no file)."""
    if not path.is_file():
        return
    import torch

    with path.open("rb") as f:
        state = pickle.load(f)  # our own file, written by _rng_state
    torch.set_rng_state(state["torch"])
    if state.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])
    venv = agent.model.get_env()
    spaces = [agent.model.action_space, *[env.action_space for env in venv.unwrapped.envs]]
    for space, saved in zip(spaces, state["action_spaces"], strict=True):
        space.np_random.bit_generator.state = saved


def save_checkpoint(run_dir: Path, agent: Agent, config: TrainConfig, clock: _Clock | None = None) -> None:
    """Write the checkpoint atomically: into checkpoint.tmp, then swap it in."""
    tmp, final, old = run_dir / "checkpoint.tmp", run_dir / "checkpoint", run_dir / "checkpoint.old"
    for stale in (tmp, old):
        if stale.exists():
            shutil.rmtree(stale)
    agent.save(tmp, replay_buffer=config.keep_replay_buffer)
    with (tmp / "rng.pkl").open("wb") as f:
        pickle.dump(_rng_state(agent), f)
    # state.json last: a checkpoint directory holding it is complete.
    state = {
        "num_timesteps": int(agent.model.num_timesteps),
        "elapsed_s": round(clock.elapsed(), 1) if clock else 0.0,
        "eval_s": round(clock.eval_s, 3) if clock else 0.0,
    }
    (tmp / "state.json").write_text(json.dumps(state))
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    if old.exists():
        shutil.rmtree(old)


def _save_final(run_dir: Path, agent: Agent, config: TrainConfig) -> None:
    """``final/``: the model and normaliser, and the replay buffer hard-linked from the checkpoint just
    written at the same step (pickling a 300k-transition buffer again costs seconds and 0.5 GB of disk)."""
    final = run_dir / "final"
    agent.save(final, replay_buffer=False)
    # Safe because checkpoints are never written in place (save_checkpoint builds checkpoint.tmp and renames
    # it): the linked file is not changed after this.
    if not config.keep_replay_buffer:
        return
    source, target = run_dir / "checkpoint" / "replay_buffer.pkl", final / "replay_buffer.pkl"
    target.unlink(missing_ok=True)
    try:
        os.link(source, target)
    except OSError:  # a file system without hard links
        shutil.copy2(source, target)


def recover_checkpoint(run_dir: Path) -> None:
    """After a kill between the two renames of :func:`save_checkpoint`, put the newest complete one back."""
    final = run_dir / "checkpoint"
    if final.exists():
        return
    for candidate in (run_dir / "checkpoint.tmp", run_dir / "checkpoint.old"):
        if (candidate / "state.json").is_file():
            candidate.rename(final)
            return


def checkpoint_step(run_dir: Path) -> int | None:
    """Samples done at the last checkpoint of ``run_dir``, or None."""
    state = Path(run_dir) / "checkpoint" / "state.json"
    return int(json.loads(state.read_text())["num_timesteps"]) if state.is_file() else None


def train(config: TrainConfig, run_dir: str | Path, *, resume: bool = False) -> Path:
    """Run (or resume) one training run in ``run_dir``; returns the directory.

    Raises:
        ValueError: a bad config, a basis that does not fit the env, or a run directory that already holds
            another run (use ``resume=True`` to continue it).
    """
    run_dir = Path(run_dir)
    saved = run_dir / "config.yaml"
    if saved.exists() and not TrainConfig.load(saved).same_learning(config):
        raise ValueError(f"{saved} differs from the given config; resume with that file (--config {saved})")
    if (run_dir / "done.json").is_file():
        return run_dir
    if saved.exists() and not resume:
        raise ValueError(
            f"{run_dir} already holds a run; pass --resume to continue it or choose another --out"
        )
    basis = _check_sar_basis(config)
    if config.method is Method.CURR and not (Path(config.init_from) / "final" / "model.zip").is_file():  # type: ignore[arg-type]
        raise ValueError(f"init_from {config.init_from}: not a finished run (no final/model.zip)")
    run_dir.mkdir(parents=True, exist_ok=True)
    with _exclusive(run_dir):
        return _train_locked(config, run_dir, basis, resume)


@contextmanager
def _exclusive(run_dir: Path) -> Iterator[None]:
    """Refuse a second process on one run directory (an advisory lock; the OS drops it when one dies)."""
    with open(run_dir / ".lock", "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"{run_dir} is being trained by another process; wait or stop it") from None
        yield


def _discard_records(run_dir: Path) -> None:
    """A start from scratch in a directory whose earlier attempt died before its first checkpoint: that
    attempt's rows and TensorBoard events describe a policy that no longer exists."""
    for table in ("metrics.csv", "evals.csv", CONTRIBUTIONS):
        (run_dir / table).unlink(missing_ok=True)
    if (run_dir / "tb").is_dir():
        shutil.rmtree(run_dir / "tb")


def _drop_metrics_after(metrics: Path, step: int) -> None:
    """Rows written after the checkpoint a resume starts from (the run repeats those samples)."""
    if not metrics.is_file():
        return
    lines = metrics.read_text().splitlines(keepends=True)
    kept = lines[:1] + [line for line in lines[1:] if line.strip() and float(line.split(",")[0]) <= step]
    if len(kept) != len(lines):
        metrics.write_text("".join(kept))


def _train_locked(config: TrainConfig, run_dir: Path, basis: SynergyBasis | None, resume: bool) -> Path:
    saved = run_dir / "config.yaml"
    config.save(saved)
    if basis is not None and not (run_dir / "synergies.npz").is_file():
        basis.save(run_dir / "synergies.npz")  # the run keeps the basis it was trained with
    cfg = config.agent
    venv = make_vec_env([_env_factory(config, basis, rank) for rank in range(cfg.n_envs)], cfg)
    venv.seed(config.seed)
    ckpt = run_dir / "checkpoint"
    recover_checkpoint(run_dir)
    resuming = resume and checkpoint_step(run_dir) is not None
    if not resuming:
        _discard_records(run_dir)
    if resuming:
        agent = Agent.load(ckpt, cfg, venv, replay_buffer=config.keep_replay_buffer)
        _restore_rng_state(agent, ckpt / "rng.pkl")
        step = int(agent.model.num_timesteps)
        venv.seed(config.seed + step)  # loading reseeded the envs with the run's seed: don't replay episodes
        for table in ("metrics.csv", "evals.csv", CONTRIBUTIONS):
            _drop_metrics_after(run_dir / table, step)
    elif config.method is Method.CURR:
        source = Path(config.init_from) / "final"  # type: ignore[arg-type]
        agent = Agent.load(source, cfg, venv, replay_buffer=config.keep_replay_buffer)
        agent.model.num_timesteps = 0
        agent.model.learning_starts = 0  # the play policy acts from the first step; no random warm-up
        agent.model.seed = config.seed
        venv.seed(config.seed)
    else:
        agent = Agent.create(cfg, venv, seed=config.seed)
    _log_losses_to_tensorboard(agent, run_dir)
    clock = _clock_before(run_dir) if resume else _Clock(0.0)
    remaining = config.steps - int(agent.model.num_timesteps)
    with _Stop() as stop:
        if remaining > 0:
            agent.model.learn(
                remaining,
                callback=_callback(run_dir, config, agent, stop, clock),
                reset_num_timesteps=False,
                log_interval=50,
            )
        save_checkpoint(run_dir, agent, config, clock)
        if stop.requested:
            raise RunInterrupted(f"stopped at step {agent.model.num_timesteps}; resume with --resume")
    _save_final(run_dir, agent, config)
    import torch

    done = {
        "num_timesteps": int(agent.model.num_timesteps),
        "wall_clock_s": round(clock.elapsed(), 1),
        "eval_s": round(clock.eval_s, 3),
        "torch_threads": torch.get_num_threads(),  # the last attempt's (sar train --threads, sweep's pinning)
    }
    write_json_atomically(run_dir / "done.json", done)
    venv.close()
    return run_dir
