"""What happens around SB3's ``learn`` loop: metrics rows, evaluations during training, checkpoints, a
progress bar, and stopping on SIGINT / SIGTERM (:class:`Progress`, the one callback :func:`sar.train.train`
passes)."""

from __future__ import annotations

import signal
import sys
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm

from sar.agents import Agent
from sar.files import open_table, read_table
from sar.runconfig import TrainConfig
from sar.rundir import (
    CONTRIBUTIONS,
    EVAL_COLUMNS,
    METRICS_COLUMNS,
    Clock,
    has_tensorboard,
    save_checkpoint,
    tensorboard_writer,
)
from sar.seeding import evaluation_seed
from sar.tasks import task_for_env
from sar.wrappers import SynergyActionWrapper


class Stop:
    """SIGINT / SIGTERM set a flag; the training callback stops at the next env step."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        self.requested = True

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def log_losses_to_tensorboard(agent: Agent, run_dir: Path) -> None:
    """SB3's own scalars (train/actor_loss, train/critic_loss, train/ent_coef, ...) into ``run_dir/tb``."""
    if not has_tensorboard():
        return
    from stable_baselines3.common.logger import configure

    agent.model.set_logger(configure(str(run_dir / "tb"), ["tensorboard"]))


def synergy_wrapper(env: Any) -> SynergyActionWrapper | None:
    """The :class:`SynergyActionWrapper` inside ``env``'s wrapper chain, or None."""
    while env is not None:
        if isinstance(env, SynergyActionWrapper):
            return env
        env = getattr(env, "env", None)
    return None


class Evaluator:
    """Evaluations during training: every ``eval_every`` samples, on a separate env wrapped like the
    training envs (``make_env``), with the training normaliser frozen, on the run's evaluation episode set
    (:func:`sar.seeding.evaluation_seed`): the learning curves of the paper's figures."""

    def __init__(
        self, run_dir: Path, config: TrainConfig, agent: Agent, clock: Clock, make_env: Callable[[], gym.Env]
    ) -> None:
        self.config, self.agent, self.clock, self.run_dir = config, agent, clock, run_dir
        self.make_env = make_env
        from sar.distances import check_run

        rows = read_table(run_dir / "evals.csv")
        check_run(run_dir, config.env_id, rows)  # never new distances after ones measured before the fix
        self.last = int(rows[-1]["step"]) if rows else -1
        metric = task_for_env(config.env_id).metric
        self.key = f"eval/{metric.column}"
        self.latest: float | None = float(rows[-1][self.key]) if rows else None
        self.file, self.writer = open_table(run_dir / "evals.csv", EVAL_COLUMNS)
        self.env: gym.Env | None = None

    def maybe(self, step: int, tb: Any, *, final: bool = False) -> None:
        every = self.config.eval_every
        due = self.last < 0 or step // every > self.last // every  # at 0 and on each multiple of `every`
        if not (due or (final and step > self.last)):
            return
        from sar.distances import VERSION_COLUMN
        from sar.evaluate import DISTANCE_VERSION, evaluate

        if self.env is None:
            self.env = self.make_env()
        start = time.monotonic()
        wrapper = synergy_wrapper(self.env)
        if wrapper is not None:
            wrapper.take_usage()
        result = evaluate(
            self.agent.policy(deterministic=True),
            self.env,
            self.config.eval_episodes,
            seed=evaluation_seed(self.config.seed),
        )
        self.clock.eval_s += time.monotonic() - start
        if wrapper is not None:
            self._write_usage(step, wrapper.take_usage())
        summary = result.summary()
        self.writer.writerow({
            "step": step, "time/train_s": round(self.clock.training(), 2), **summary,
            VERSION_COLUMN: DISTANCE_VERSION,  # how this row's distances are measured (sar.distances)
        })  # fmt: skip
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


class Progress(BaseCallback):
    """Episode metrics to metrics.csv, evaluations and checkpoints every K samples, a progress bar, and a
    stop on signal."""

    def __init__(
        self,
        run_dir: Path,
        config: TrainConfig,
        agent: Agent,
        stop: Stop,
        clock: Clock,
        make_eval_env: Callable[[], gym.Env],
    ) -> None:
        super().__init__()
        self.run_dir, self.config, self.agent, self.stop, self.clock = run_dir, config, agent, stop, clock
        self.make_eval_env = make_eval_env

    def _on_training_start(self) -> None:
        config, run_dir = self.config, self.run_dir
        self.returns: deque[float] = deque(maxlen=100)
        self.solved: deque[float] = deque(maxlen=100)
        self.current = np.zeros(config.agent.n_envs)
        self.any_solved = np.zeros(config.agent.n_envs, dtype=bool)
        self.episodes = 0
        self.next_row, self.rows_at = config.log_every_episodes, 0
        self.last_ckpt = self.num_timesteps
        self.t0, self.n0 = self.clock.training(), self.num_timesteps
        self.csv_file, self.writer = open_table(run_dir / "metrics.csv", METRICS_COLUMNS)
        self.evals = None
        if config.eval_every:
            self.evals = Evaluator(run_dir, config, self.agent, self.clock, self.make_eval_env)
        # after kill -9, points past the checkpoint at N are dropped and written again (those at N were
        # written before it)
        purge = self.num_timesteps + 1 if self.num_timesteps else None
        self.tb = tensorboard_writer(run_dir, purge_step=purge)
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
        if self.stop.requested:
            # SB3 stores this step's transition only if we return True: don't count what isn't stored.
            self.model.num_timesteps -= self.config.agent.n_envs
            return False
        return True

    def _write_row(self) -> None:
        self.next_row = self.episodes + self.config.log_every_episodes
        self.rows_at = self.episodes
        sps = (self.num_timesteps - self.n0) / max(self.clock.training() - self.t0, 1e-9)
        row = {
            "step": self.num_timesteps,
            "episodes": self.episodes,
            "train/return": float(np.mean(self.returns)),
            "train/success_any": float(np.mean(self.solved)),
            "train/sps": sps,
            "time/train_s": round(self.clock.training(), 2),
        }
        self.writer.writerow(row)
        self.csv_file.flush()
        if self.tb is not None:
            for key in ("train/return", "train/success_any", "train/sps"):
                self.tb.add_scalar(key, row[key], self.num_timesteps)
        shown = {"ret": f"{row['train/return']:.1f}"}
        if task_for_env(self.config.env_id).metric.is_success:  # legs' `solved` is not success
            shown["success"] = f"{row['train/success_any']:.2f}"
        if self.evals is not None and self.evals.latest is not None:
            shown["eval"] = f"{self.evals.latest:.2f}"
        self.bar.set_postfix(shown, refresh=False)

    def _on_rollout_start(self) -> None:
        # After the last rollout's transitions are stored and its gradient steps done: buffer, weights and
        # step counter agree.
        if self.evals is not None:
            self.evals.maybe(self.num_timesteps, self.tb)
        if self.num_timesteps - self.last_ckpt >= self.config.checkpoint_every:
            save_checkpoint(self.run_dir, self.agent, self.config, self.clock)
            self.last_ckpt = self.num_timesteps

    def _on_training_end(self) -> None:
        if self.episodes > self.rows_at:  # the episodes since the last row: one final row
            self._write_row()
        if self.evals is not None:
            # a stop before the end should be quick (the resumed run evaluates later); at the end, not
            # evaluating now would lose the final point, since a resume then has nothing left to train
            if not self.stop.requested or self.num_timesteps >= self.config.steps:
                self.evals.maybe(self.num_timesteps, self.tb, final=True)
            self.evals.close()
        self.bar.close()
        self.csv_file.close()
        if self.tb is not None:
            self.tb.close()
