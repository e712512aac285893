"""A run's evaluation split across worker processes, with the records a serial evaluation gives.

Evaluation is a large share of an experiment's compute (500 episodes per env, four or five envs, every
policy), and one evaluation uses one core. Episode k of an evaluation set starts from its own reset seed
(:func:`sar.evaluate.episode_seed`) and a deterministic policy's actions depend only on its observations, so
the set can be cut into blocks of episode indices, each block run by a worker process holding its own copy
of the policy and env, and the blocks' records put back in index order: the same records as one process
(tested). Each worker is pinned to one of the cores given to the caller and runs torch on one thread.

A stochastic policy draws from torch's RNG, whose stream would depend on the split, so it is evaluated in
one process.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from sar.evaluate import EpisodeRecord, EvalResult, evaluate
from sar.lifeline import die_with

BLOCK = 25
"""Episodes per task handed to a worker: small enough to balance the load (episodes differ in length by
up to 50x: a dropped object ends one at its first steps) and to move the progress bar."""

_WORKER: dict[str, Any] = {}


def available_cores() -> list[int]:
    """The cores this process may run on (its CPU affinity)."""
    return sorted(os.sched_getaffinity(0))


def _start_worker(
    run_dir: str, env_id: str, which: str, phi: float | None, cores: list[int], parent: int
) -> None:
    """Worker initialiser: pin to a core of its own, one torch thread, load the policy and env once.

    The evaluating process (``parent``) is in charge of its workers. They die with it, even by kill -9
    (an idle pool worker would otherwise wait on its task queue forever; checked against ``parent`` so a
    death before this line counts too). They leave its process group, so that Ctrl-C at a terminal or a
    group's SIGTERM (timeout(1), a batch system) reaches it alone: it ends the pool, rather than finding
    its workers dead and reporting a broken pool. SIGINT is ignored for the moment before; SIGTERM keeps
    its default, which the pool's own clean-up of a broken pool uses."""
    die_with(parent, signal.SIGKILL)
    os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    identity = mp.current_process()._identity  # 1, 2, ... for the pool's workers
    index = (identity[0] - 1) if identity else 0
    os.sched_setaffinity(0, {cores[index % len(cores)]})
    from sar import origin

    origin.silence()  # the parent warned, once, about a run from elsewhere (evaluate_in_workers)
    import torch

    torch.set_num_threads(1)
    from sar.runs import Run

    run = Run.open(run_dir)
    _WORKER["policy"] = run.policy(which, deterministic=True)
    _WORKER["env"] = run.make_env(env_id, phi=phi)


def _run_block(task: tuple[int, int, list[int]]) -> list[EpisodeRecord]:
    episodes, seed, indices = task
    result = evaluate(_WORKER["policy"], _WORKER["env"], episodes, seed, True, indices=indices)
    return list(result.episodes)


def _context() -> Any:
    """'fork' while torch is not imported here (workers start in a fraction of a second), else 'spawn':
    forking a process whose torch thread pools may be running can deadlock."""
    if "torch" not in sys.modules and "fork" in mp.get_all_start_methods():
        return mp.get_context("fork")
    return mp.get_context("spawn")


def evaluate_in_workers(
    run_dir: Path,
    env_id: str,
    episodes: int,
    seed: int,
    *,
    workers: int,
    which: str = "final",
    phi: float | None = None,
    progress: bool = False,
    cores: Sequence[int] | None = None,
) -> EvalResult:
    """Evaluate the deterministic policy of the run in ``run_dir`` on ``episodes`` episodes of the set
    ``seed``, in ``workers`` processes pinned to ``cores`` (default: this process's); the records equal
    those of :func:`sar.evaluate.evaluate` in one process."""
    from sar.origin import check_before_unpickling

    check_before_unpickling(Path(run_dir) / which)  # here, once, rather than in each worker
    cores = list(cores) if cores is not None else available_cores()
    workers = max(1, min(workers, len(cores), episodes))
    blocks = [list(range(i, min(i + BLOCK, episodes))) for i in range(0, episodes, BLOCK)]
    tasks = [(episodes, seed, block) for block in blocks]
    records: list[EpisodeRecord] = []
    with ProcessPoolExecutor(
        workers,
        mp_context=_context(),
        initializer=_start_worker,
        initargs=(str(run_dir), env_id, which, phi, cores, os.getpid()),
    ) as pool:
        bar = tqdm(total=episodes, desc=f"eval {env_id} ({workers} workers)", unit="ep", disable=not progress,
                   leave=False)  # fmt: skip
        for part in pool.map(_run_block, tasks):  # in task order: the records come back in index order
            records += part
            bar.update(len(part))
        bar.close()
    from sar.tasks import task_for_env

    return EvalResult(env_id, task_for_env(env_id).metric.value, int(seed), True, tuple(records))
