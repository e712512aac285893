"""One episode of a fixed policy, with MuJoCo instability detection: shared by recording and evaluation.

MuJoCo flags a bad qacc / qvel / qpos (seen on myoHandReorientOOD-v0), resets the state itself, and the env
reports ``terminated``; the step that did it carries a reward computed on the reset state. Such an episode
is stopped at that step and marked ``unstable`` so its callers can count it and keep it out of their data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from sar.policies import Policy

StepHook = Callable[[np.ndarray, dict[str, Any]], bool]
"""Called after each stable step with (action sent, info); returning False marks the episode unstable."""


def unstable_warnings(env: gym.Env) -> int:
    """Count of MuJoCo's bad qacc / qvel / qpos warnings since the data was last reset (0 if not MuJoCo)."""
    data = getattr(env.unwrapped, "data", None)
    if data is None or not hasattr(data, "warning"):
        return 0
    import mujoco  # here, not at import: `import sar` must leave MUJOCO_GL choosable (sar.video)

    unstable = (
        mujoco.mjtWarning.mjWARN_BADQACC,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQPOS,
    )
    return int(sum(data.warning[int(w)].number for w in unstable))


@dataclass(frozen=True)
class Episode:
    """What one episode did, up to its end or its first unstable step (excluded)."""

    episode_return: float
    length: int
    unstable: bool
    last_info: dict[str, Any]
    terminated: bool = False  # ended by the env's own termination (a fall), not a time limit


def run_episode(
    env: gym.Env,
    act: Policy,
    *,
    seed: int | None,
    on_step: StepHook | None = None,
    on_reset: Callable[[], None] | None = None,
) -> Episode:
    """Reset ``env`` (with ``seed``; None continues its RNG) and step ``act`` until the episode ends.

    ``on_reset`` runs right after the reset (to read the start state). Stops early, with
    ``unstable=True``, at the first step MuJoCo flags or that ``on_step`` rejects; that step's reward and
    length are not counted.
    """
    obs, _ = env.reset(seed=seed)
    if on_reset is not None:
        on_reset()
    base = unstable_warnings(env)
    total, length, info, done, terminated = 0.0, 0, {}, False, False
    while not done:
        action = np.asarray(act(obs))
        obs, reward, terminated, truncated, info = env.step(action)
        if unstable_warnings(env) > base or (on_step is not None and not on_step(action, info)):
            return Episode(total, length, True, info)
        total += float(reward)
        length += 1
        done = bool(terminated or truncated)
    return Episode(total, length, False, info, bool(terminated))
