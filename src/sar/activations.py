"""Record the data synergies are fitted on: (frames x muscles) activations from rollouts of any policy.

Paper, Sec. "Synergy Acquisition": after the play phase, muscle activation time series are recorded from
the play policy. Which quantity is recorded depends on the env family (:func:`probe_for`): MuJoCo's muscle
activation states ``data.act`` where the model has muscles, the applied actions otherwise (robots).

A model is recorded as it acts by default: its sampled (stochastic) actions, as the reference tutorial's
``get_activations`` does (``model.predict(o, deterministic=False)``). A deterministic policy on an env with a
fixed initial pose (myoLegWalk-v0, ``reset_type: init``) replays one episode over and over; every set counts
its distinct episodes and frames (:func:`distinct_frames`, :func:`distinct_episodes`), and
:meth:`ActivationSet.check_fit` refuses a fit on too few distinct frames (docs/synergies.md).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from sar._npz import read_npz, write_npz
from sar.envs import env_id, opened
from sar.errors import SarError
from sar.policies import PolicyLike, describe_policy, resolve_policy
from sar.rollout import run_episode
from sar.synergies import as_enum

RECORDING_FILE = "activations.npz"
"""The file a recipe's synergy phase keeps its recording in, beside the basis fitted on it
(:class:`sar.experiments.phases.SynergyPhase`); ``sar inspect --activations`` and the ablations read it."""


FORMAT_VERSION = 1
FILE_KIND = "activations"

DISTINCT_DECIMALS = 6
"""Frames are compared after rounding to this many decimals (a tolerance of 1e-6; activations lie in
[0, 1], so this is far below any difference a synergy fit could use)."""
MIN_DISTINCT_PER_SYNERGY = 10
"""A fit of N synergies needs at least this many distinct frames per synergy."""


def distinct_frames(frames: np.ndarray, decimals: int = DISTINCT_DECIMALS) -> int:
    """Number of distinct rows of ``frames`` after rounding to ``decimals`` decimals."""
    rows = np.round(np.asarray(frames, dtype=np.float64), decimals) + 0.0  # + 0.0: -0.0 equals 0.0
    if rows.ndim != 2 or rows.shape[0] == 0:
        return 0
    packed = np.ascontiguousarray(rows).view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1])))
    return int(np.unique(packed).size)


def distinct_episodes(frames: np.ndarray, lengths: np.ndarray) -> int:
    """Number of distinct episodes: episodes whose frames are bit-identical (same length, same bytes) count
    once."""
    splits = np.cumsum(np.asarray(lengths, dtype=np.int64))[:-1]
    episodes = np.split(np.ascontiguousarray(frames), splits) if len(lengths) else []
    return len({hashlib.sha256(np.ascontiguousarray(e).tobytes()).hexdigest() for e in episodes})


def recording_mode(policy: PolicyLike, deterministic: bool) -> str:
    """How a policy's actions were chosen: 'random' (uniform), else 'deterministic' or 'stochastic'."""
    if isinstance(policy, str) and policy == "random":
        return "random"
    return "deterministic" if deterministic else "stochastic"


@contextmanager
def _seeded_torch(seed: int, enabled: bool) -> Iterator[None]:
    """Seed torch's RNG (which SB3 models sample their actions from) for the block, restoring the caller's
    RNG state afterwards; a no-op when disabled or without torch."""
    if not enabled:
        yield
        return
    try:
        import torch
    except ImportError:
        yield
        return
    devices = list(range(torch.cuda.device_count())) if torch.cuda.is_initialized() else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


class Probe(StrEnum):
    """What is recorded per frame."""

    MUSCLE = "muscle-activation"
    """``data.act``: muscle activations in [0, 1], one per muscle (MyoSuite)."""
    ACTION = "action"
    """The action the env received, clipped to its bounds (robots: joint targets, torques)."""


def probe_for(env: gym.Env) -> Probe:
    """The probe of ``env``'s family: muscle activations when its MuJoCo model has activation states
    for every actuator, the applied actions when it has none."""
    model = getattr(env.unwrapped, "model", None)
    na = int(getattr(model, "na", 0) or 0)
    if na == 0:
        return Probe.ACTION
    n_act = int(np.prod(env.action_space.shape))
    if na != n_act:
        raise ValueError(
            f"{env_id(env)} has {na} activation states for {n_act} actions; sar supports all-muscle or "
            "muscle-free action spaces (pass probe='action' to record actions instead)"
        )
    return Probe.MUSCLE


@dataclass(frozen=True, eq=False)
class ActivationSet:
    """Recorded frames with their episodes.

    ``frames`` (F x M) float32; ``episode_returns`` (E,) and ``episode_lengths`` (E,) of the kept episodes,
    whose lengths sum to F; ``info`` holds the env id, probe, seed, policy and the counts of dropped
    (unstable, filtered) episodes.
    """

    frames: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    env_id: str
    probe: Probe
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.frames.ndim != 2:
            raise ValueError(f"frames must be 2-D (frames x muscles); got shape {self.frames.shape}")
        if self.episode_returns.shape != self.episode_lengths.shape:
            raise ValueError("episode_returns and episode_lengths must have one entry per episode")
        if int(self.episode_lengths.sum()) != self.frames.shape[0]:
            raise ValueError(
                f"episode lengths sum to {int(self.episode_lengths.sum())}, not {self.frames.shape[0]} frames"
            )

    @property
    def n_muscles(self) -> int:
        return int(self.frames.shape[1])

    @property
    def distinct_frames(self) -> int:
        """Distinct frames, compared at a tolerance of 1e-6 (:func:`distinct_frames`)."""
        cached = self.__dict__.get("_distinct_frames")
        if cached is None:
            cached = distinct_frames(self.frames)
            object.__setattr__(self, "_distinct_frames", cached)
        return cached

    @property
    def distinct_episodes(self) -> int:
        """Distinct episodes: bit-identical episodes count once (:func:`distinct_episodes`)."""
        cached = self.__dict__.get("_distinct_episodes")
        if cached is None:
            cached = distinct_episodes(self.frames, self.episode_lengths)
            object.__setattr__(self, "_distinct_episodes", cached)
        return cached

    def distinct_counts(self) -> dict[str, Any]:
        """``distinct_episodes``, ``distinct_frames`` and the tolerance frames are compared at (header)."""
        return {
            "distinct_episodes": self.distinct_episodes,
            "distinct_frames": self.distinct_frames,
            "distinct_tolerance": 10.0**-DISTINCT_DECIMALS,
        }

    @property
    def recording(self) -> str:
        """'stochastic', 'deterministic' or 'random' as recorded; 'unknown' for a set made by hand."""
        mode = self.info.get("recording")
        if mode is None and "deterministic" in self.info:  # files written before the mode was recorded
            mode = "deterministic" if self.info["deterministic"] else "stochastic"
        return str(mode) if mode is not None else "unknown"

    def check_fit(self, n_synergies: int) -> list[str]:
        """Whether these frames can carry a fit of ``n_synergies`` synergies.

        Raises:
            SarError: (a ``ValueError``) fewer than ``MIN_DISTINCT_PER_SYNERGY * n_synergies`` distinct
                frames (the episodes repeat one another).

        Returns:
            Warning messages (one line each): fewer than half of the frames are distinct.

        An ``n_synergies`` larger than the number of muscles is left to the fit to refuse.
        """
        if n_synergies > self.n_muscles:
            return []
        frames, distinct = int(self.frames.shape[0]), self.distinct_frames
        episodes, unique = len(self.episode_lengths), self.distinct_episodes
        need = MIN_DISTINCT_PER_SYNERGY * int(n_synergies)
        repeats = (
            f"{episodes - unique:,} of {episodes:,} recorded episodes repeat another one exactly"
            if unique < episodes
            else "the recorded frames repeat one another"
        )
        fix = "record stochastically (the default) or from randomised resets"
        if distinct < need:
            raise SarError(
                f"only {distinct:,} distinct frames among {frames:,} for N={n_synergies} synergies "
                f"(need >= {need:,}): {repeats} ({self.recording} recording); {fix}"
            )
        if 2 * distinct < frames:
            return [
                f"only {distinct:,} of {frames:,} frames are distinct ({distinct / frames:.0%}): {repeats} "
                f"({self.recording} recording), so the fit weighs the repeated ones more; {fix}"
            ]
        return []

    def episodes(self) -> list[np.ndarray]:
        """The frames split per episode."""
        return np.split(self.frames, np.cumsum(self.episode_lengths)[:-1])

    def save(self, path: str | Path) -> Path:
        header = {
            "kind": FILE_KIND,
            "format_version": FORMAT_VERSION,
            "env_id": self.env_id,
            "probe": self.probe.value,
            "frames": int(self.frames.shape[0]),
            "muscles": self.n_muscles,
            **self.info,
            **self.distinct_counts(),
        }
        arrays = {
            "frames": self.frames,
            "episode_returns": self.episode_returns,
            "episode_lengths": self.episode_lengths,
        }
        return write_npz(path, header, arrays)

    @classmethod
    def load(cls, path: str | Path) -> ActivationSet:
        header, arrays = read_npz(
            path,
            kind=FILE_KIND,
            max_version=FORMAT_VERSION,
            required=("frames", "episode_returns", "episode_lengths"),
        )
        reserved = {"kind", "format_version", "env_id", "probe", "frames", "muscles"}
        try:
            return cls(
                frames=arrays["frames"],
                episode_returns=arrays["episode_returns"],
                episode_lengths=arrays["episode_lengths"].astype(np.int64),
                env_id=str(header.get("env_id")),
                probe=as_enum(Probe, header.get("probe"), "probe"),
                info={k: v for k, v in header.items() if k not in reserved},
            )
        except ValueError as exc:
            raise ValueError(f"{path}: inconsistent activation file ({exc})") from exc


def record_activations(
    env: gym.Env | str,
    policy: PolicyLike = "random",
    episodes: int = 10,
    seed: int = 0,
    *,
    keep_percentile: float | None = None,
    deterministic: bool = False,
    probe: Probe | str | None = None,
    algo: str = "sac",
    progress: bool = True,
) -> ActivationSet:
    """Roll out ``policy`` for ``episodes`` episodes and record one frame per env step.

    Args:
        env: an env, or a registered id (MyoSuite ids register when myosuite is imported).
        policy: 'random', a path to a saved SB3 model, an object with ``predict``, or ``obs -> action``.
        episodes: number of episodes to roll out (before dropping any).
        seed: seeds the first reset (later resets continue the env's RNG), the random policy, and torch's
            RNG while recording (an SB3 model samples its stochastic actions from it; the caller's torch RNG
            state is restored afterwards), so one seed gives identical frames.
        keep_percentile: if given (0-100), keep only episodes whose return is at least this percentile of
            the recorded returns. The reference tutorial keeps those above the 80th percentile of 100
            separate preview episodes; here the threshold comes from the recorded episodes themselves.
        deterministic: passed to a model's ``predict``: False (default) records the policy as it acts, its
            sampled actions, as the reference tutorial does; True records its mean action, which on an env
            with a fixed initial pose (myoLegWalk-v0) repeats one episode. A plain callable acts as it was
            made; pass the mode it was made with so the header says the right one.
        probe: override the family's probe (:func:`probe_for`).
        algo: algorithm of a model given by path.
        progress: show a progress bar.

    Episodes in which MuJoCo reported an unstable simulation (bad qacc/qvel/qpos, after which it resets
    the state itself) or that produced non-finite frames are dropped whole and counted in
    ``info['unstable_episodes']``. ``info`` also holds the recording mode (``recording``: 'stochastic',
    'deterministic' or 'random') and the counts of distinct episodes and frames of the kept episodes
    (``distinct_episodes``, ``distinct_frames``).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer; got {episodes!r}")
    if keep_percentile is not None and not 0.0 <= keep_percentile <= 100.0:
        raise ValueError(f"keep_percentile must lie in [0, 100]; got {keep_percentile}")
    with opened(env) as env:
        chosen = probe_for(env) if probe is None else as_enum(Probe, probe, "probe")
        act = resolve_policy(policy, env, seed=seed, deterministic=deterministic, algo=algo)
        space = env.action_space
        kept_frames: list[np.ndarray] = []
        returns: list[float] = []
        lengths: list[int] = []
        unstable = 0
        mode = recording_mode(policy, deterministic)
        bar = tqdm(
            range(episodes), desc=f"collect {env_id(env)}", unit="ep", disable=not progress, leave=False
        )
        with _seeded_torch(seed, enabled=mode == "stochastic"):
            for episode in bar:
                frames: list[np.ndarray] = []

                def record(action: np.ndarray, _info: dict, frames: list[np.ndarray] = frames) -> bool:
                    if chosen is Probe.MUSCLE:
                        frame = np.array(env.unwrapped.data.act, dtype=np.float64)
                    else:
                        frame = np.clip(action.astype(np.float64).reshape(-1), space.low, space.high)
                    frames.append(frame)
                    return bool(np.all(np.isfinite(frame)))

                outcome = run_episode(env, act, seed=seed if episode == 0 else None, on_step=record)
                if outcome.unstable or not outcome.length:
                    unstable += int(outcome.unstable)
                    continue
                kept_frames.append(np.stack(frames))
                returns.append(outcome.episode_return)
                lengths.append(outcome.length)
                bar.set_postfix(frames=sum(lengths), unstable=unstable)
        bar.close()
        if not kept_frames:
            raise ValueError(f"all {episodes} episodes were unstable; nothing was recorded")
        returns_arr = np.asarray(returns)
        keep = np.ones(len(returns), dtype=bool)
        threshold = None
        if keep_percentile is not None:
            threshold = float(np.percentile(returns_arr, keep_percentile))
            keep = returns_arr >= threshold
        frames_arr = np.concatenate([f for f, k in zip(kept_frames, keep, strict=True) if k]).astype(
            np.float32
        )
        acts = ActivationSet(
            frames=frames_arr,
            episode_returns=returns_arr[keep],
            episode_lengths=np.asarray(lengths, dtype=np.int64)[keep],
            env_id=str(env_id(env)),
            probe=chosen,
            info={
                "seed": int(seed),
                "episodes_requested": int(episodes),
                "unstable_episodes": int(unstable),
                "filtered_episodes": int((~keep).sum()),
                "keep_percentile": keep_percentile,
                "return_threshold": threshold,
                "policy": describe_policy(policy, act),
                "deterministic": bool(deterministic),
                "recording": mode,
            },
        )
        acts.info.update(acts.distinct_counts())
        return acts
