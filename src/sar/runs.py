"""A run directory as an object: its config, its policy, and envs built as the policy saw them.

Evaluation goes through here so that a policy is always paired with the action wrapper and the observation
statistics it was trained with (paper, Sec. "Testing phases": zero-shot tests reuse the trained policy
unchanged; nothing is retrained or refitted).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym

from sar.agents import Agent
from sar.envs import make_env
from sar.errors import SarError
from sar.evaluate import EvalResult, evaluate
from sar.policies import Policy
from sar.runconfig import Method, TrainConfig
from sar.rundir import KEPT_BASIS, checkpoint_step, policy_fingerprint, scored_matches, tensorboard_writer
from sar.synergies import SynergyBasis
from sar.wrappers import SynergyActionWrapper


@dataclass(frozen=True)
class Run:
    """The run in ``path`` (a directory written by :func:`sar.train.train`)."""

    path: Path

    @classmethod
    def open(cls, path: str | Path) -> Run:
        path = Path(path)
        if not (path / "config.yaml").is_file():
            raise SarError(f"{path}: not a run directory (no config.yaml); give the --out of `sar train`")
        return cls(path)

    @property
    def config(self) -> TrainConfig:
        return TrainConfig.load(self.path / "config.yaml")

    @property
    def done(self) -> bool:
        return (self.path / "done.json").is_file()

    @property
    def steps_done(self) -> int:
        """Samples of the finished run, or of its last checkpoint (0 if none)."""
        if self.done:
            return int(json.loads((self.path / "done.json").read_text())["num_timesteps"])
        return checkpoint_step(self.path) or 0

    def agent(self, which: str = "final") -> Agent:
        """The saved agent: ``final`` (a finished run) or ``checkpoint`` (the latest checkpoint)."""
        if which not in ("final", "checkpoint"):
            raise SarError(f"which must be 'final' or 'checkpoint'; got {which!r}")
        directory = self.path / which
        if not (directory / "model.zip").is_file():
            hint = "the run has not finished; use --checkpoint" if which == "final" else "no checkpoint yet"
            raise SarError(f"{self.path}: no {which}/model.zip ({hint})")
        return Agent.load(directory, self.config.agent, None)

    def policy(self, which: str = "final", deterministic: bool = True) -> Policy:
        return self.agent(which).policy(deterministic)

    def make_env(self, env_id: str | None = None, *, phi: float | None = None) -> gym.Env:
        """``env_id`` (default: the run's own env) wrapped as the run's policy acts on it; for SAR-RL,
        ``phi`` replaces the trained blend weight (the paper's post hoc modulation of SAR's weight)."""
        config = self.config
        if phi is not None and config.method is not Method.SAR:
            raise SarError(f"phi applies to SAR-RL runs only; {self.path} is a {config.method.value} run")
        env = make_env(env_id or config.env_id)
        if config.method is Method.SAR:
            basis = self.basis()
            weight = config.phi if phi is None else phi
            # the action layout is the trained one: N + O entries if it was trained with phi < 1
            env = SynergyActionWrapper(
                env, basis, weight, decoding=config.decoding, task_specific=config.phi < 1.0
            )
        return env

    def basis(self) -> SynergyBasis:
        """A SAR-RL run's basis: the copy it made at its start and trained on (runs made before copies were
        kept read ``config.synergies``)."""
        kept = self.path / KEPT_BASIS
        return SynergyBasis.load(kept if kept.is_file() else self.config.synergies)  # type: ignore[arg-type]

    def fingerprint(self, which: str = "final") -> dict[str, Any]:
        """What identifies the saved policy ``which`` (:func:`sar.rundir.policy_fingerprint`)."""
        return policy_fingerprint(self.path, which)

    def scored_now(self, result_path: Path, which: str = "final") -> bool:
        """Whether the result in ``result_path`` scored the policy now saved as ``which`` (a retrained run,
        or one whose result predates the record, needs evaluating again)."""
        if not Path(result_path).is_file():
            return False
        try:
            scored = EvalResult.load(result_path).scored
        except SarError:
            raise  # a result measured as no longer (walking distances before 2026-12-24): the fix is named
        except (ValueError, KeyError, TypeError):
            return False
        return scored_matches(scored, self.path, which)

    def eval_path(self, env_id: str, which: str = "final") -> Path:
        """``eval/<env>.json`` for the final policy, ``eval/<env>.checkpoint.json`` for the checkpoint."""
        return self.path / "eval" / (f"{env_id}.json" if which == "final" else f"{env_id}.{which}.json")


def evaluate_run(
    run: Run | str | Path,
    env_id: str | None = None,
    episodes: int = 100,
    seed: int = 0,
    *,
    which: str = "final",
    deterministic: bool = True,
    progress: bool = False,
    output: str | Path | None = None,
    phi: float | None = None,
    workers: int = 1,
) -> EvalResult:
    """Evaluate a run's saved policy on ``env_id`` (default: its training env) and save the JSON.

    With ``workers`` > 1 a deterministic policy's episodes are split across that many processes, one core
    each (:mod:`sar.evalpool`), with the same records as one process.

    The result goes to ``run/eval/<env_id>.json`` (``<env_id>.checkpoint.json`` for the checkpoint, or
    ``output``), and its summary to the run's TensorBoard
    log as ``eval/<env_id>/...`` scalars at the run's step count.
    """
    run = run if isinstance(run, Run) else Run.open(run)
    env_id = env_id or run.config.env_id
    scored = run.fingerprint(which)
    if workers > 1 and deterministic and episodes > 1:
        from sar.evalpool import evaluate_in_workers

        result = evaluate_in_workers(
            run.path, env_id, episodes, seed, workers=workers, which=which, phi=phi, progress=progress
        )
    else:
        policy = run.policy(which, deterministic)
        env = run.make_env(env_id, phi=phi)
        try:
            result = evaluate(policy, env, episodes, seed, deterministic, progress=progress)
        finally:
            env.close()
    result = replace(result, scored={**scored, **({} if phi is None else {"phi": phi})})
    result.save(output or run.eval_path(env_id, which))
    if phi is None:  # a post hoc phi is not the run's own score
        _log_scalars(run.path, env_id, result.summary(), run.steps_done)
    return result


def _log_scalars(run_dir: Path, env_id: str, summary: dict[str, Any], step: int) -> None:
    writer = tensorboard_writer(run_dir)
    if writer is None:
        return
    for key, value in summary.items():
        writer.add_scalar(key.replace("eval/", f"eval/{env_id}/", 1), value, step)
    writer.close()
