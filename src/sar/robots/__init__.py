"""Robots beyond physiology (paper, Sec. "Extending SAR beyond physiological control"): the Shadow Hand of
gymnasium-robotics and gymnasium's Humanoid. Synergies are coordinated joint targets or torques here: the
activation probe records the applied actions (:func:`sar.activations.probe_for`) and the synergy wrapper
blends within the env's own action bounds (:mod:`sar.wrappers`).

``import sar`` registers the Shadow Hand variants by name only (gymnasium-robotics is imported when one is
made); :func:`adapt` is what :func:`sar.envs.make_env` applies to every goal-based robot env.
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np

from sar.errors import SarError

SHADOW_VARIANTS = {"capsule": "sarShadowCapsuleRotate-v0", "cylinder": "sarShadowCylinderRotate-v0"}
SHADOW_REORIENT = {"8": "sarShadowReorient8-v0", "100": "sarShadowReorient100-v0"}
SHADOW_PLAY = "HandManipulateEggRotate-v1"
HUMANOID = "Humanoid-v5"


def dense(env_id: str) -> str:
    """The dense-reward id of a Shadow Hand task, named as gymnasium-robotics names its own:
    ``HandManipulateEggRotate-v1`` -> ``HandManipulateEggRotateDense-v1``, ``sarShadowCapsuleRotate-v0`` ->
    ``sarShadowCapsuleRotateDense-v0``. The reward is then minus the rotation distance to the goal (radians,
    every step) instead of -1 until success; ``is_success`` is the same. The robot recipes train on these:
    on the sparse reward, SAC without hindsight relabelling learns nothing (docs/results.md, measured)."""
    name, _, version = env_id.rpartition("-")
    if not name or name.endswith("Dense") or not re.fullmatch(r"v\d+", version):
        raise SarError(f"{env_id!r} is not a sparse-reward Shadow Hand id")
    return f"{name}Dense-{version}"


def is_dense(env_id: str) -> bool:
    """A Shadow Hand id with the dense reward (its return measures progress before any success)."""
    return is_shadow(env_id) and "Dense-v" in env_id


def is_shadow(env_id: str) -> bool:
    sparse = env_id.replace("Dense-", "-")
    return (
        env_id.startswith("HandManipulate")
        or sparse in SHADOW_VARIANTS.values()
        or sparse in SHADOW_REORIENT.values()
    )


def register() -> None:
    """The Shadow Hand variants of HandManipulateEggRotate-v1 (its kwargs and 100-step episodes), each with
    the library's sparse reward and as a :func:`dense` id with its dense one."""
    task = {"target_position": "ignore", "target_rotation": "xyz"}
    entries = [(env_id, "ShadowGeometryEnv", {"geometry": g}) for g, env_id in SHADOW_VARIANTS.items()]
    entries += [(env_id, "ShadowReorientEnv", {"objects": n}) for n, env_id in SHADOW_REORIENT.items()]
    for env_id, cls, kwargs in entries:
        for reward_type, name in (("sparse", env_id), ("dense", dense(env_id))):
            if name not in gym.registry:
                gym.register(
                    id=name,
                    entry_point=f"sar.robots.shadow:{cls}",
                    kwargs={**kwargs, **task, "reward_type": reward_type},
                    max_episode_steps=100,
                )


def prepare(env_id: str) -> None:
    """Before ``gym.make``: register gymnasium-robotics' ids (with the mujoco 4 shim) for a Shadow Hand id."""
    if is_shadow(env_id):
        from sar.robots.compat import import_gymnasium_robotics

        try:
            import_gymnasium_robotics()
        except ImportError:
            raise SarError(f"{env_id} needs gymnasium-robotics: pip install -e '.[robots]'") from None


class GoalTaskAdapter(gym.Wrapper):
    """A goal-based robot env as the rest of sar sees an env: the dict observation flattened into one
    vector (gymnasium's ``FlattenObservation``: achieved_goal, desired_goal, observation), and
    ``info['solved']`` set from the env's ``info['is_success']`` (the paper's success for the Shadow Hand;
    scored at the final step, :data:`sar.tasks.Metric.SUCCESS_FINAL`)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(gym.wrappers.FlattenObservation(env))

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "is_success" in info:
            info["solved"] = bool(np.asarray(info["is_success"]).item() > 0.5)
        return obs, reward, terminated, truncated, info


def adapt(env: gym.Env) -> gym.Env:
    """:class:`GoalTaskAdapter` around an env with a dict observation space; other envs unchanged."""
    return GoalTaskAdapter(env) if isinstance(env.observation_space, gym.spaces.Dict) else env
