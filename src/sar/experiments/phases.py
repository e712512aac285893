"""The steps of an experiment: train a run, fit synergies from a play run, evaluate a run on an env.

Each phase is identified by the path it writes, knows the paths it needs, and is done when its output exists,
so a re-invoked experiment skips finished phases and resumes a training run from its checkpoint.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sar.activations import RECORDING_FILE
from sar.checkpoints import checkpoint_step
from sar.files import last_row, write_json_atomically
from sar.runconfig import Method, TrainConfig
from sar.tasks import task_for_env
from sar.train import train

if TYPE_CHECKING:
    from sar.synergies import SynergyBasis


def weights_gone(run_dir: Path, why: str) -> str | None:
    """Why a phase that uses the final policy of the finished run in ``run_dir`` cannot start, or None.
    A results folder rebuilt from exported files (``examples/export_results.py``: small files, no weights)
    has the run's done.json without its ``final/``, so the run counts as finished and nothing would train
    it again, while the phase that needs its weights could only fail, once per retry."""
    from sar.rundir import exported

    if not exported(Path(run_dir)):
        return None
    return (
        f"{run_dir} is finished but its weights are not here (exported results keep none), and {why}; "
        f"delete {Path(run_dir) / 'done.json'} to train it again (what was made from it stays as it is: "
        "the dry run's 'made from the old weights' line names it)"
    )


STALE_ROWS = 1.5
"""A run with metrics rows past this many ``checkpoint_every`` and no checkpoint starts over (its rows are
old): the first checkpoint is written when the first ``checkpoint_every`` samples are done, a row or two
after they are logged."""


@dataclass(frozen=True)
class TrainPhase:
    """One training run (:func:`sar.train.train`) in ``run_dir``; resumed if it was started before."""

    config: TrainConfig
    run_dir: Path

    @property
    def key(self) -> Path:
        return Path(self.run_dir)

    @property
    def needs(self) -> tuple[Path, ...]:
        if self.config.method is Method.SAR:
            return (Path(self.config.synergies).parent,)  # type: ignore[arg-type]
        if self.config.method is Method.CURR:
            return (Path(self.config.init_from),)  # type: ignore[arg-type]
        return ()

    @property
    def log_path(self) -> Path:
        return Path(self.run_dir) / "log.txt"

    @property
    def steps(self) -> int:
        return self.config.steps

    def done(self) -> bool:
        return (Path(self.run_dir) / "done.json").is_file()

    def _last_row(self) -> dict[str, str]:
        """The last complete row of metrics.csv ({} before the first episodes)."""
        return last_row(Path(self.run_dir) / "metrics.csv")

    def steps_done(self) -> int:
        """Samples done so far, from the last row of metrics.csv (0 before the first episodes). Rows well
        past the first checkpoint in a run that has none are left from before, and the run starts over:
        an exported run whose done.json was deleted to train it again (its table runs to the end), or one
        whose checkpoints were lost; counted as done, they made the plan's estimate, the progress line and
        the order of ready phases take a run that starts at 0 as nearly finished."""
        if self.done():
            return self.config.steps
        try:
            step = int(float(self._last_row().get("step", 0)))
        except ValueError:
            return 0
        if step > STALE_ROWS * self.config.checkpoint_every and checkpoint_step(Path(self.run_dir)) is None:
            return 0
        return step

    def cannot_start(self) -> str | None:
        """RL+Curr continues its play run's final policy and replay buffer: see :func:`weights_gone`."""
        if self.config.method is not Method.CURR:
            return None
        return weights_gone(Path(self.config.init_from), "RL+Curr continues it")  # type: ignore[arg-type]

    def describe(self) -> str:
        c = self.config
        label = c.agent.learner_label()
        learner = "" if label == "sac" else f" with {label}"  # the paper's SAC says nothing
        return f"train {c.method.value} on {c.env_id}, {c.steps:,} samples{learner}"

    def latest(self) -> str:
        """The last metrics row as 'success 0.31' (reorientation) or 'return 412' (else), or ''."""
        row = self._last_row()
        try:
            if task_for_env(self.config.env_id).metric.is_success:
                return f"success {float(row['train/success_any']):.2f}"
            return f"return {float(row['train/return']):.0f}"
        except (KeyError, ValueError):
            return ""

    def run(self) -> None:
        train(self.config, self.run_dir, resume=(Path(self.run_dir) / "config.yaml").exists())


@dataclass(frozen=True)
class SynergyPhase:
    """Record the finished play policy's activations and fit SAR (paper, Sec. "Synergistic Action
    Representation"): ``out_dir/activations.npz``, ``out_dir/synergies.npz`` and ``out_dir/fit.json``."""

    play_dir: Path
    out_dir: Path
    env_id: str
    n_synergies: int
    episodes: int
    keep_percentile: float | None
    seed: int
    deterministic: bool = False
    """Record the play policy's mean actions instead of its sampled ones (the default: it acts as it did
    during play, as the reference tutorial records it)."""

    @property
    def key(self) -> Path:
        return Path(self.out_dir)

    @property
    def needs(self) -> tuple[Path, ...]:
        return (Path(self.play_dir),)

    @property
    def log_path(self) -> Path:
        return Path(self.out_dir) / "log.txt"

    steps = 0

    def done(self) -> bool:
        return (Path(self.out_dir) / "fit.json").is_file()

    def steps_done(self) -> int:
        return 0

    def cannot_start(self) -> str | None:
        """The activations are recorded from the play run's final policy: see :func:`weights_gone`."""
        return weights_gone(Path(self.play_dir), "the synergies are recorded from it")

    def describe(self) -> str:
        mode = "deterministic" if self.deterministic else "stochastic"
        return (
            f"record {self.episodes} {mode} play episodes on {self.env_id}, fit {self.n_synergies} synergies"
        )

    def run(self) -> None:
        fit_synergies_from_play(
            self.play_dir,
            self.out_dir,
            env_id=self.env_id,
            n_synergies=self.n_synergies,
            episodes=self.episodes,
            keep_percentile=self.keep_percentile,
            seed=self.seed,
            deterministic=self.deterministic,
        )


def fit_synergies_from_play(
    play_dir: str | Path,
    out_dir: str | Path,
    *,
    env_id: str,
    n_synergies: int,
    episodes: int,
    keep_percentile: float | None,
    seed: int,
    deterministic: bool = False,
    progress: bool = False,
) -> Path:
    """Roll out the play run's final policy (with its saved observation statistics; its sampled actions, or
    its mean ones with ``deterministic``), record activations, fit SAR with ``n_synergies``; returns the
    basis path. ``fit.json`` is written last.

    Raises:
        SarError: the recording has fewer than 10 x ``n_synergies`` distinct frames
            (:meth:`sar.activations.ActivationSet.check_fit`); ``activations.npz`` is kept for a look.
    """
    from sar.activations import record_activations
    from sar.runs import Run
    from sar.seeding import recording_seed
    from sar.synergies import fit_reporting_warnings

    start = time.monotonic()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    policy = Run.open(play_dir).policy("final", deterministic=deterministic)
    acts = record_activations(
        env_id,
        policy,
        episodes,
        recording_seed(seed),  # the run seed's recording stream (sar.seeding), not the play run's envs'
        keep_percentile=keep_percentile,
        deterministic=deterministic,
        progress=progress,
    )
    acts.save(out_dir / RECORDING_FILE)
    repeats = acts.check_fit(n_synergies)
    counts = {
        "recording": acts.recording,
        "distinct_episodes": acts.distinct_episodes,
        "distinct_frames": acts.distinct_frames,
    }
    basis, messages = fit_reporting_warnings(
        acts.frames,
        n_synergies,
        seed=seed,
        source={
            "play_run": str(play_dir),
            "env_id": env_id,
            "episodes": len(acts.episode_lengths),
            **counts,
        },
    )
    messages = repeats + messages
    for message in messages:
        print(f"warning: {message}", file=sys.stderr)
    path = basis.save(out_dir / "synergies.npz")
    summary = {
        "frames": int(acts.frames.shape[0]),
        "episodes_requested": int(acts.info["episodes_requested"]),
        "episodes_kept": len(acts.episode_lengths),
        "filtered_episodes": int(acts.info["filtered_episodes"]),
        **counts,
        "unstable_episodes": acts.info["unstable_episodes"],
        "n_synergies": basis.n_synergies,
        "vaf": float(basis.explained_vaf),
        "vaf_curve": [float(v) for v in basis.vaf],
        "warnings": messages,
        "wall_clock_s": round(time.monotonic() - start, 1),
    }
    write_json_atomically(out_dir / "fit.json", summary, indent=1)
    return path


@dataclass(frozen=True)
class EvalPhase:
    """Evaluate the finished run in ``run_dir`` on each of ``env_ids`` (:func:`sar.runs.evaluate_run`); one
    JSON per env in ``run_dir/eval/``, envs already evaluated are skipped."""

    run_dir: Path
    env_ids: tuple[str, ...]
    episodes: int
    seed: int
    phi: float | None = None
    """SAR-RL only: evaluate with this blend weight instead of the trained one (``<env>.phi-<phi>.json``)."""

    @property
    def key(self) -> Path:
        folder = Path(self.run_dir) / "eval"
        return folder if self.phi is None else folder / f"phi-{self.phi:g}"

    def output(self, env_id: str) -> Path:
        return self.key / f"{env_id}.json"

    @property
    def needs(self) -> tuple[Path, ...]:
        return (Path(self.run_dir),)

    @property
    def log_path(self) -> Path:
        return self.key / "log.txt"

    steps = 0

    def done(self) -> bool:
        """Every env's result exists and scored the run's final policy as it is now (its step and the
        hashes of its weights and basis): a retrained run is evaluated again."""
        return all(self.current(env) for env in self.env_ids)

    def current(self, env_id: str) -> bool:
        from sar.runs import Run

        path = self.output(env_id)
        return path.is_file() and Run(Path(self.run_dir)).scored_now(path)

    def steps_done(self) -> int:
        return 0

    def cannot_start(self) -> str | None:
        """An env not yet scored needs the run's final policy: see :func:`weights_gone`."""
        return weights_gone(Path(self.run_dir), "evaluating it on a new env needs it")

    def describe(self) -> str:
        at = "" if self.phi is None else f" at phi {self.phi:g}"
        return f"evaluate on {', '.join(self.env_ids)}{at}, {self.episodes} episodes each"

    def run(self) -> None:
        from sar.evalpool import available_cores
        from sar.runs import evaluate_run

        for env_id in self.env_ids:
            if not self.current(env_id):
                evaluate_run(
                    self.run_dir,
                    env_id,
                    self.episodes,
                    self.seed,
                    output=self.output(env_id),
                    phi=self.phi,
                    workers=len(available_cores()),  # every core the scheduler gave this phase
                )


VAF_OF_SUBSET = (
    "1 - SSE / centred variance of decode(encode(x)) over the fit's frames, through these synergies"
)


def subset_vaf(basis: SynergyBasis, frames: Any = None) -> dict[str, Any]:
    """The VAF fields of a derived basis' ``basis.json``: ``vaf``, its own; for a subset also
    ``vaf_of_fit`` and how ``vaf`` was computed (:data:`VAF_OF_SUBSET`), or only ``vaf_of_fit`` when the
    fit's frames are not at hand. A subset's synergies span less than the fit's PCA subspace, so the fit's
    VAF overstates theirs (the first 8 of 20 were written with the 20's until 2026-12-24)."""
    if not basis.is_subset:
        return {"vaf": float(basis.explained_vaf)}
    fit = {"vaf_of_fit": float(basis.explained_vaf)}
    if frames is None:
        return fit
    return {"vaf": basis.reconstruction_vaf(frames), **fit, "vaf_how": VAF_OF_SUBSET}


@dataclass(frozen=True)
class DerivedBasisPhase:
    """A basis derived from a synergy phase's output without new rollouts, written to
    ``out_dir/synergies.npz`` with ``basis.json`` (how it was derived) last; subclasses say how."""

    synergy_dir: Path
    out_dir: Path

    steps = 0

    @property
    def key(self) -> Path:
        return Path(self.out_dir)

    @property
    def needs(self) -> tuple[Path, ...]:
        return (Path(self.synergy_dir),)

    @property
    def log_path(self) -> Path:
        return Path(self.out_dir) / "log.txt"

    def done(self) -> bool:
        out = Path(self.out_dir)
        return (out / "synergies.npz").is_file() and (out / "basis.json").is_file()

    def steps_done(self) -> int:
        return 0

    def save(self, basis: SynergyBasis, info: dict[str, Any], frames: Any = None) -> None:
        """Write the basis and ``basis.json``. Its ``vaf`` is the basis' own on the fitting ``frames``; a
        subset's also records ``vaf_of_fit``, the fit it came from (:attr:`SynergyBasis.explained_vaf`),
        which spans more, and without ``frames`` only that."""
        Path(self.out_dir).mkdir(parents=True, exist_ok=True)
        basis.save(Path(self.out_dir) / "synergies.npz")
        info = {**info, "n_synergies": basis.n_synergies, **subset_vaf(basis, frames)}
        write_json_atomically(Path(self.out_dir) / "basis.json", info, indent=1)


@dataclass(frozen=True)
class SubsetPhase(DerivedBasisPhase):
    """The first ``count`` synergies of a fitted basis as a basis of their own
    (:meth:`sar.synergies.SynergyBasis.subset`; synergies are ordered by the variance they account for). The
    paper's few-shot transfer to real objects "leveraged only the first eight synergies"."""

    count: int

    def describe(self) -> str:
        return f"keep the first {self.count} synergies of {self.synergy_dir}"

    def run(self) -> None:
        from sar.activations import ActivationSet
        from sar.synergies import SynergyBasis

        basis = SynergyBasis.load(Path(self.synergy_dir) / "synergies.npz").subset(range(self.count))
        recorded = Path(self.synergy_dir) / RECORDING_FILE  # the fit's frames, where the fit kept them
        frames = ActivationSet.load(recorded).frames if recorded.is_file() else None
        info = {"kind": f"first {self.count} synergies", "of": str(self.synergy_dir)}
        self.save(basis, info, frames)


@dataclass(frozen=True)
class FilePhase:
    """The smallest phase: done once the file ``key`` exists, its log (and ``attempts.jsonl``) beside it.

    A base for a phase of one's own, which only writes :meth:`run` (writing ``key`` last); the scheduler
    and both backends take it as they take the phases above. The runner's tests and
    benchmarks/startup.py build their stand-in phases on it.
    """

    key: Path
    needs: tuple[Path, ...] = ()
    steps: int = 0
    """Its share of the progress bar (0: a phase that trains nothing)."""

    @property
    def log_path(self) -> Path:
        return self.key.parent / "log.txt"

    def done(self) -> bool:
        return self.key.is_file()

    def steps_done(self) -> int:
        return 0

    def describe(self) -> str:
        return f"{type(self).__name__} -> {self.key}"

    def run(self) -> None:
        raise NotImplementedError(f"{type(self).__name__} must say what it does: write run()")


Phase = TrainPhase | SynergyPhase | EvalPhase | SubsetPhase | FilePhase
