"""Every random stream of a run, derived from ``numpy.random.SeedSequence(seed)``.

``seed + rank`` (SB3's ``VecEnv.seed``) makes neighbouring seeds share streams: with 4 envs, seeds 0 and 1
would share three of their four env streams. Here each purpose and each env rank gets its own child of the
run's seed sequence (``SeedSequence(seed, spawn_key=key)`` is the child that ``SeedSequence(seed).spawn``
would give at that key), hashed to a 32-bit integer for gymnasium's ``reset(seed=...)``. No two
(seed, purpose, rank, start) keys share a child, so runs of different seeds, the envs of one run, a resumed
run's envs and the evaluation episode sets are independent streams.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from sar.errors import SarError


class Stream(IntEnum):
    """The purposes a run draws random numbers for (the first entry of a child's spawn key)."""

    TRAIN_ENV = 0
    """Resets and action-space samples of training env ``rank`` (from the run's start or a resume)."""
    EVALUATION = 1
    """The episode set of every evaluation of the run's policies (during training and after)."""
    AGENT = 2
    """The learner: network initialisation, exploration noise, replay sampling (torch, numpy, random)."""
    RECORDING = 3
    """Rolling out the play policy to record activations."""


def stream_seed(seed: int, stream: Stream, *key: int) -> int:
    """A 32-bit seed for ``stream`` (and ``key``, e.g. env rank and start step) of run seed ``seed``."""
    if seed < 0 or any(k < 0 for k in key):
        raise SarError(f"seeds and stream keys must be non-negative; got seed {seed}, key {key}")
    child = np.random.SeedSequence(seed, spawn_key=(int(stream), *(int(k) for k in key)))
    return int(child.generate_state(1, np.uint32)[0])


def env_seeds(seed: int, n_envs: int, start_step: int = 0) -> list[int]:
    """Seeds of the training envs' first resets: one per rank, and new ones for a run resumed at
    ``start_step`` (so the resumed run does not replay its first episodes)."""
    return [stream_seed(seed, Stream.TRAIN_ENV, rank, start_step) for rank in range(n_envs)]


def evaluation_seed(seed: int) -> int:
    """The seed fixing the episode set of the run's evaluations (the same for every method of one seed,
    so their scores are paired)."""
    return stream_seed(seed, Stream.EVALUATION)


def agent_seed(seed: int) -> int:
    """The learner's seed (SB3's ``seed``: torch, numpy, random and the action space)."""
    return stream_seed(seed, Stream.AGENT)


def recording_seed(seed: int) -> int:
    """The seed of a play policy's activation recording."""
    return stream_seed(seed, Stream.RECORDING)
