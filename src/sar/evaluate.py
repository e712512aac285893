"""Evaluate a fixed policy: per-episode records and the family's metrics, never any training or refitting.

Paper, Sec. "Testing phases": reorientation is scored by success (the reference counts ``info['solved']``
at any step; the paper's text defines success by the final rotational error, so both are reported),
locomotion by distance walked. Unstable-simulation episodes are counted, and kept out of the success and
distance averages by the stated rule :attr:`EvalResult.stable`.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from sar.envs import env_id, opened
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
    unstable: bool


@dataclass(frozen=True)
class EvalResult:
    """Per-episode records of one policy on one env, and their summaries."""

    env_id: str
    metric: str
    seed: int
    deterministic: bool
    episodes: tuple[EpisodeRecord, ...]

    @property
    def stable(self) -> list[EpisodeRecord]:
        """Episodes without a MuJoCo instability reset: the denominator of every rate below."""
        return [e for e in self.episodes if not e.unstable]

    def _mean(self, key: str) -> float:
        values = [float(getattr(e, key)) for e in self.stable]
        return float(np.mean(values)) if values else float("nan")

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
    def unstable_episodes(self) -> int:
        return sum(e.unstable for e in self.episodes)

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
        }

    def headline(self) -> float:
        """The task's headline metric: success at any step (or at the final one), distance, or return."""
        if self.metric == Metric.SUCCESS:
            return self.success_any
        if self.metric == Metric.SUCCESS_FINAL:
            return self.success_final
        return self.mean_distance if self.metric == Metric.DISTANCE else self.mean_return

    def to_json(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "metric": self.metric,
            "seed": self.seed,
            "deterministic": self.deterministic,
            "summary": self.summary(),
            "episodes": [asdict(e) for e in self.episodes],
        }

    def save(self, path: str | Path) -> Path:
        """Write the JSON atomically (a kill leaves no truncated file that looks finished)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=1))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> EvalResult:
        data = json.loads(Path(path).read_text())
        return cls(
            env_id=data["env_id"],
            metric=data["metric"],
            seed=int(data["seed"]),
            deterministic=bool(data["deterministic"]),
            episodes=tuple(EpisodeRecord(**e) for e in data["episodes"]),
        )


def _walk_direction(env: gym.Env) -> np.ndarray:
    base = env.unwrapped
    direction = np.array([getattr(base, "target_x_vel", 0.0), getattr(base, "target_y_vel", 1.0)], float)
    norm = np.linalg.norm(direction)
    return direction / norm if norm > 0 else np.array([0.0, 1.0])


def _solved(info: dict[str, Any]) -> bool:
    return bool(np.asarray(info.get("solved", False)).item())


def _com_xy(env: gym.Env) -> np.ndarray:
    """Whole-body centre of mass in the ground plane (MuJoCo's ``subtree_com`` of the world body)."""
    return np.array(env.unwrapped.data.subtree_com[0][:2], dtype=np.float64)


def evaluate(
    policy: PolicyLike,
    env: gym.Env | str,
    episodes: int,
    seed: int = 0,
    deterministic: bool = True,
    *,
    progress: bool = False,
) -> EvalResult:
    """Run ``episodes`` episodes of a fixed ``policy`` on ``env`` and record each.

    Args:
        policy: 'random', a callable ``obs -> action``, or a model with ``predict`` (its normaliser, if any,
            must be inside the callable: see ``sar.agents.Agent.policy``).
        env: an env (already wrapped as the policy expects), or an env id.
        episodes: number of episodes.
        seed: seeds the first reset; later resets continue the env's RNG, so a seed fixes the episode set.
        deterministic: passed to a model's ``predict``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer; got {episodes!r}")
    with opened(env) as env:
        name = env_id(env)
        task = task_for_env(name)
        act = resolve_policy(policy, env, seed=seed, deterministic=deterministic)
        walking = task.metric == Metric.DISTANCE
        direction = _walk_direction(env) if walking else None
        records = []
        for episode in tqdm(
            range(episodes), desc=f"eval {name}", unit="ep", disable=not progress, leave=False
        ):
            seen = {"solved_any": False, "start": None}

            def on_reset(seen: dict = seen) -> None:
                seen["start"] = _com_xy(env) if walking else None

            def on_step(_action: np.ndarray, info: dict, seen: dict = seen) -> bool:
                seen["solved_any"] = seen["solved_any"] or _solved(info)
                return True

            outcome = run_episode(
                env, act, seed=seed if episode == 0 else None, on_step=on_step, on_reset=on_reset
            )
            walked = walking and not outcome.unstable
            records.append(
                EpisodeRecord(
                    episode_return=outcome.episode_return,
                    length=outcome.length,
                    solved_any=bool(seen["solved_any"]),
                    solved_final=_solved(outcome.last_info),
                    distance=float((_com_xy(env) - seen["start"]) @ direction) if walked else 0.0,
                    unstable=outcome.unstable,
                )
            )
        return EvalResult(name, task.metric.value, int(seed), bool(deterministic), tuple(records))
