"""Shared fixtures: a fake env that echoes the action it receives, and synthetic synergy data."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest


class EchoEnv(gym.Env):
    """Returns the action it received as its observation; records every action (no physics)."""

    def __init__(self, low: np.ndarray | float = -1.0, high: np.ndarray | float = 1.0, dim: int = 39) -> None:
        self.action_space = gym.spaces.Box(
            np.broadcast_to(np.asarray(low, np.float32), (dim,)).copy(),
            np.broadcast_to(np.asarray(high, np.float32), (dim,)).copy(),
            dtype=np.float32,
        )
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float64)
        self.received: list[np.ndarray] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape), {}

    def step(self, action):
        self.received.append(np.array(action, copy=True))
        return np.asarray(action, np.float64), 0.0, False, False, {}


def _myo_sigmoid(a: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-5.0 * (a - 0.5)))


def _identity(a: np.ndarray) -> np.ndarray:
    return a


class SigmoidEchoEnv(EchoEnv):
    """An echo env whose ``_apply_action`` maps actions to ``data.ctrl`` like MyoSuite's hand envs."""

    def __init__(self, dim: int = 39, sigmoid: bool = True, fn=None) -> None:
        super().__init__(-1.0, 1.0, dim)
        self.data = SimpleNamespace(ctrl=np.zeros(dim))
        self._fn = fn or (_myo_sigmoid if sigmoid else _identity)

    def _apply_action(self, action):
        self.data.ctrl[:] = self._fn(np.asarray(action, np.float64))


@pytest.fixture
def echo_env() -> EchoEnv:
    return EchoEnv()


def mixed_sources(k: int = 6, muscles: int = 39, frames: int = 4000, seed: int = 0):
    """``k`` independent non-Gaussian sources mixed into ``muscles`` channels (noise-free).

    Returns (data, sources, mixing) with data = sources @ mixing + offset.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(frames)
    sources = np.stack(
        [
            rng.uniform(-1, 1, frames),
            np.sign(np.sin(t / 17.0)),
            rng.laplace(size=frames),
            np.sin(t / 5.3) ** 3,
            rng.exponential(size=frames) - 1.0,
            ((t % 53) / 53.0) - 0.5,
        ][:k],
        axis=1,
    )
    sources = (sources - sources.mean(0)) / sources.std(0)
    mixing = np.abs(rng.normal(size=(k, muscles))) * 0.1
    data = sources @ mixing + 0.3
    return data, sources, mixing


@pytest.fixture(scope="session")
def synthetic():
    return mixed_sources()
