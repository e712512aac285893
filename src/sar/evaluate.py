"""Evaluate a fixed policy: per-episode records and the family's metrics, never any training or refitting.

Paper, Sec. "Testing phases": reorientation is scored by success (the reference counts ``info['solved']``
at any step; the paper's text defines success by the final rotational error, so both are reported),
locomotion by distance walked.

Unstable-simulation episodes (MuJoCo reset the state mid-episode) are reported both ways: counted as
failures with no credit for distance, 0 m or what they walked if that was backwards (``success_any``,
``success_final``, ``mean_distance``: the rule of the summary tables and the claims, so a policy that breaks
the simulation is not rewarded for it), and left out
(``*_stable``: the rule of earlier versions, :attr:`EvalResult.stable`). ``distinct_episodes`` counts
episodes that differ in what was measured: on an env whose resets are all the same (myoLegWalk-v0 starts
from one pose) a deterministic policy repeats one episode, and N episodes measure it once.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from sar.envs import env_id, opened
from sar.errors import SarError
from sar.files import write_json_atomically
from sar.policies import PolicyLike, resolve_policy
from sar.rollout import run_episode
from sar.tasks import Metric, task_for_env


@dataclass(frozen=True)
class EpisodeRecord:
    """One evaluation episode."""

    episode_return: float
    length: int
    solved_any: bool
    solved_final: bool
    distance: float
    """Metres walked along the target direction (0 off the legs); of an unstable episode, up to its last
    stable step, which the scores credit only when below 0 (:meth:`EvalResult.values`)."""
    unstable: bool


@dataclass(frozen=True)
class EvalResult:
    """Per-episode records of one policy on one env, and their summaries."""

    env_id: str
    metric: str
    seed: int
    deterministic: bool
    episodes: tuple[EpisodeRecord, ...]
    scored: dict[str, Any] | None = None
    """What was evaluated (:func:`sar.rundir.policy_fingerprint`: step, hashes of weights and basis), for
    results of a run's saved policy; None otherwise and in files written before it was recorded."""

    @property
    def stable(self) -> list[EpisodeRecord]:
        """Episodes without a MuJoCo instability reset: the denominator of the ``*_stable`` rates."""
        return [e for e in self.episodes if not e.unstable]

    def values(self, key: str, *, stable_only: bool = False) -> np.ndarray:
        """One :class:`EpisodeRecord` field per episode, an unstable episode counting as a failure: not
        solved, and no credit for distance (0 m, or what it walked if that was backwards, so that breaking
        the simulation never scores above walking backwards); its return and length are what it gathered
        until then. Or the stable episodes' values only."""
        chosen = self.stable if stable_only else self.episodes

        def value(e: EpisodeRecord) -> float:
            if e.unstable and key in ("solved_any", "solved_final"):
                return 0.0
            if e.unstable and key == "distance":  # a NaN stays NaN, for the claims to refuse
                return min(0.0, float(e.distance)) if np.isfinite(e.distance) else float(e.distance)
            return float(getattr(e, key))

        return np.array([value(e) for e in chosen])

    def _mean(self, key: str, *, stable_only: bool = False) -> float:
        values = self.values(key, stable_only=stable_only)
        return float(np.mean(values)) if values.size else float("nan")

    @property
    def success_any(self) -> float:
        return self._mean("solved_any")

    @property
    def success_final(self) -> float:
        return self._mean("solved_final")

    @property
    def mean_return(self) -> float:
        return self._mean("episode_return")

    @property
    def mean_distance(self) -> float:
        return self._mean("distance")

    @property
    def mean_length(self) -> float:
        return self._mean("length")

    @property
    def success_any_stable(self) -> float:
        return self._mean("solved_any", stable_only=True)

    @property
    def success_final_stable(self) -> float:
        return self._mean("solved_final", stable_only=True)

    @property
    def mean_distance_stable(self) -> float:
        return self._mean("distance", stable_only=True)

    @property
    def unstable_episodes(self) -> int:
        return sum(e.unstable for e in self.episodes)

    @property
    def distinct_episodes(self) -> int:
        """Episodes that differ in return, length, success or distance (to 1e-9)."""
        return len(
            {
                (
                    round(e.episode_return, 9),
                    e.length,
                    e.solved_any,
                    e.solved_final,
                    round(e.distance, 9),
                    e.unstable,
                )
                for e in self.episodes
            }
        )

    def summary(self) -> dict[str, Any]:
        """The headline numbers, namespaced for logs (``eval/...``)."""
        return {
            "eval/success_any": self.success_any,
            "eval/success_final": self.success_final,
            "eval/return": self.mean_return,
            "eval/distance_m": self.mean_distance,
            "eval/length": self.mean_length,
            "eval/episodes": len(self.episodes),
            "eval/unstable_episodes": self.unstable_episodes,
            "eval/distinct_episodes": self.distinct_episodes,
            "eval/success_any_stable": self.success_any_stable,
            "eval/success_final_stable": self.success_final_stable,
            "eval/distance_m_stable": self.mean_distance_stable,
        }

    def headline(self) -> float:
        """The task's headline metric: success at any step (or at the final one), distance, or return."""
        if self.metric == Metric.SUCCESS:
            return self.success_any
        if self.metric == Metric.SUCCESS_FINAL:
            return self.success_final
        return self.mean_distance if self.metric == Metric.DISTANCE else self.mean_return

    def to_json(self) -> dict[str, Any]:
        data = {
            "env_id": self.env_id,
            "metric": self.metric,
            "seed": self.seed,
            "deterministic": self.deterministic,
            "summary": self.summary(),
            "episodes": [asdict(e) for e in self.episodes],
        }
        if self.scored is not None:
            data["scored"] = self.scored
        if self.metric == Metric.DISTANCE:
            data["distance_version"] = DISTANCE_VERSION
        return data

    def save(self, path: str | Path) -> Path:
        """Write the JSON atomically (a kill leaves no truncated file that looks finished)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_json_atomically(path, self.to_json(), indent=1)

    @classmethod
    def load(cls, path: str | Path) -> EvalResult:
        """Read a saved result; one of walking distances measured before :data:`DISTANCE_VERSION` is
        refused, with the command that fixes it."""
        data = json.loads(Path(path).read_text())
        if data.get("metric") == Metric.DISTANCE and data.get("distance_version", 1) < DISTANCE_VERSION:
            raise SarError(
                f"{path}: its walking distances were measured before the fix of 2026-12-24 (they count "
                "walking forward as negative); run `sar fix-distances RESULTS` once on the results folder "
                "that holds it"
            )
        return cls(
            env_id=data["env_id"],
            metric=data["metric"],
            seed=int(data["seed"]),
            deterministic=bool(data["deterministic"]),
            episodes=tuple(EpisodeRecord(**e) for e in data["episodes"]),
            scored=data.get("scored"),
        )


def episode_seed(seed: int, index: int) -> int:
    """The reset seed of episode ``index`` of the evaluation set ``seed``: the index-th child of
    ``numpy.random.SeedSequence(seed)`` (:mod:`sar.seeding`), independent of the episodes before it."""
    child = np.random.SeedSequence(seed, spawn_key=(int(index),))
    return int(child.generate_state(1, np.uint32)[0])


DISTANCE_VERSION = 2
"""How walking distances are measured: 2 (since 2026-12-24) along the world direction the env's velocity
reward asks for, so that walking forward counts as positive. Files without it (version 1) measured along
+target, the negative of that (:mod:`sar.distances` fixes them: ``sar fix-distances RESULTS``)."""


def _walk_direction(env: gym.Env) -> np.ndarray:
    """The unit vector, in the world's ground plane, along which the env's velocity reward asks the centre
    of mass to move. MyoSuite's walking envs score their ``_get_com_velocity``, the mass-weighted
    ``-cvel[3:5]``: minus the world-frame velocity (the root joint moved at +1 m/s along world y reads -1
    there; tests/test_distances.py pins it). Their target (``target_x_vel``, ``target_y_vel``) = (0, 1.2)
    therefore asks for world -y, which is the way the model faces (its toes ahead of its heels)."""
    base = env.unwrapped
    target = np.array([getattr(base, "target_x_vel", 0.0), getattr(base, "target_y_vel", 1.0)], float)
    norm = np.linalg.norm(target)
    return -target / norm if norm > 0 else np.array([0.0, -1.0])


def _solved(info: dict[str, Any]) -> bool:
    return bool(np.asarray(info.get("solved", False)).item())


def walked_distance(env: gym.Env, start: np.ndarray) -> float:
    """Metres the whole-body centre of mass moved from ``start`` (its ground-plane position at the reset)
    along the direction the env's velocity reward asks for (:func:`_walk_direction`; world -y, forward,
    for myoLegWalk-v0): walking forward is positive."""
    return float((_com_xy(env) - start) @ _walk_direction(env))


MAX_STEP_M = 0.5
"""The most the centre of mass can move in one control step and still be a body walking (myoLegWalk's step
is 10 ms: 50 m/s); an unstable episode's distance is what it had walked before its first larger move."""


def _com_xy(env: gym.Env) -> np.ndarray:
    """Whole-body centre of mass in the ground plane (MuJoCo's ``subtree_com`` of the world body)."""
    return np.array(env.unwrapped.data.subtree_com[0][:2], dtype=np.float64)


@contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Torch on one thread while evaluating: a batch-of-one forward gains nothing from more, and its
    floating-point sums differ with the thread count, so a serial evaluation on a machine with N cores would
    not give the records of evaluation workers (one thread each, :mod:`sar.evalpool`) or of another
    machine."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def evaluate(
    policy: PolicyLike,
    env: gym.Env | str,
    episodes: int,
    seed: int = 0,
    deterministic: bool = True,
    *,
    progress: bool = False,
    indices: Sequence[int] | None = None,
) -> EvalResult:
    """Run ``episodes`` episodes of a fixed ``policy`` on ``env`` and record each.

    Args:
        policy: 'random', a callable ``obs -> action``, or a model with ``predict`` (its normaliser, if any,
            must be inside the callable: see ``sar.agents.Agent.policy``).
        env: an env (already wrapped as the policy expects), or an env id.
        episodes: number of episodes.
        seed: fixes the episode set: episode k starts from ``reset(seed=episode_seed(seed, k))``, so each
            episode is fixed by its index alone (the first n of a larger set are the n-episode set, and
            the episodes can be split across processes: :func:`sar.runs.evaluate_run`).
        deterministic: passed to a model's ``predict``.
        indices: evaluate only these episodes of the set (default: ``range(episodes)``).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise SarError(f"episodes must be a positive integer; got {episodes!r}")
    with opened(env) as env, _one_torch_thread():
        name = env_id(env)
        task = task_for_env(name)
        act = resolve_policy(policy, env, seed=seed, deterministic=deterministic)
        walking = task.metric == Metric.DISTANCE
        records = []
        chosen = range(episodes) if indices is None else indices
        for episode in tqdm(chosen, desc=f"eval {name}", unit="ep", disable=not progress, leave=False):
            seen: dict[str, Any] = {"solved_any": False, "start": None, "distance": 0.0, "physical": True}

            def on_reset(seen: dict = seen) -> None:
                seen["start"] = seen["last"] = _com_xy(env) if walking else None

            def on_step(_action: np.ndarray, info: dict, seen: dict = seen) -> bool:
                seen["solved_any"] = seen["solved_any"] or _solved(info)
                if walking and seen["physical"]:  # what an episode that breaks later had walked
                    now = _com_xy(env)
                    # MuJoCo flags only values past 1e10: the steps before a blow-up can already be off
                    seen["physical"] = (
                        bool(np.isfinite(now).all()) and np.hypot(*(now - seen["last"])) <= MAX_STEP_M
                    )
                    if seen["physical"]:
                        seen["distance"], seen["last"] = walked_distance(env, seen["start"]), now
                return True

            outcome = run_episode(
                env, act, seed=episode_seed(seed, episode), on_step=on_step, on_reset=on_reset
            )
            if walking and not outcome.unstable:
                seen["distance"] = walked_distance(env, seen["start"])
            records.append(
                EpisodeRecord(
                    episode_return=outcome.episode_return,
                    length=outcome.length,
                    solved_any=bool(seen["solved_any"]),
                    solved_final=_solved(outcome.last_info),
                    distance=seen["distance"],  # of an unstable one: up to its last stable step
                    unstable=outcome.unstable,
                )
            )
        return EvalResult(name, task.metric.value, int(seed), bool(deterministic), tuple(records))
