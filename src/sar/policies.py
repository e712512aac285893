"""Any policy as one callable ``obs -> action``: random, a plain function, or an SB3 / sbx model."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from sar.errors import SarError

Policy = Callable[[np.ndarray], np.ndarray]
PolicyLike = Policy | Literal["random"] | str | Path | Any
ALGORITHMS = ("sac", "simba", "tqc", "crossq", "td3", "ppo")


def random_policy(space: gym.spaces.Space, seed: int | None) -> Policy:
    """Uniform random actions from ``space``, seeded."""
    space.seed(seed)

    def act(_obs: np.ndarray) -> np.ndarray:
        return np.asarray(space.sample())

    act.description = "random"  # type: ignore[attr-defined]
    return act


def model_policy(model: Any, deterministic: bool = True) -> Policy:
    """Wrap an object with SB3's ``predict(obs, deterministic=...)`` (SB3, sbx, sb3-contrib models)."""

    def act(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=deterministic)
        return np.asarray(action)

    act.description = f"{type(model).__name__} ({'deterministic' if deterministic else 'stochastic'})"  # type: ignore[attr-defined]
    return act


def load_model(path: str | Path, algo: str = "sac") -> Any:
    """Load a saved stable-baselines3 model (``.zip``) of algorithm ``algo``.

    Raises:
        ValueError: missing file, unknown algorithm, or a file that is not such a model.
    """
    path = Path(path)
    if not path.is_file():
        raise SarError(f"{path}: no such policy file (give 'random' or a saved model .zip)")
    algo = algo.lower()
    if algo not in ALGORITHMS:
        raise SarError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGORITHMS)}")
    try:
        if algo in ("tqc", "crossq"):
            import sb3_contrib

            cls = sb3_contrib.TQC if algo == "tqc" else sb3_contrib.CrossQ
        elif algo == "simba":  # SAC with sar.simba networks; the zip names the policy class
            from stable_baselines3 import SAC as cls
        else:
            import stable_baselines3 as sb3

            cls = getattr(sb3, algo.upper())
    except ImportError as exc:
        raise SarError(f"loading {algo} models needs {exc.name}; pip install stable-baselines3") from exc
    from sar.origin import check_before_unpickling

    check_before_unpickling(path.parent)  # a zip unpickles: warn if it is not from a run made here
    try:
        return cls.load(path, device="cpu")
    except Exception as exc:  # SB3 raises many kinds on a foreign or corrupt zip
        raise SarError(f"{path}: not a loadable {algo.upper()} model ({type(exc).__name__}: {exc})") from exc


def resolve_policy(
    policy: PolicyLike,
    env: gym.Env,
    *,
    seed: int | None = None,
    deterministic: bool = True,
    algo: str = "sac",
) -> Policy:
    """Turn ``policy`` into a callable: 'random', a path to a saved model, a model, or a callable."""
    if isinstance(policy, str) and policy == "random":
        return random_policy(env.action_space, seed)
    if isinstance(policy, str | Path):
        return model_policy(load_model(policy, algo), deterministic)
    if hasattr(policy, "predict"):
        return model_policy(policy, deterministic)
    if callable(policy):
        return policy
    raise TypeError(
        f"policy must be 'random', a model path, a model with predict(), or a callable; got {policy!r}"
    )


def describe_policy(policy: PolicyLike, resolved: Policy) -> str:
    """A short description for metadata."""
    if isinstance(policy, str | Path) and policy != "random":
        return f"{Path(policy).name}: {getattr(resolved, 'description', 'model')}"
    return str(getattr(resolved, "description", getattr(policy, "__name__", type(policy).__name__)))
