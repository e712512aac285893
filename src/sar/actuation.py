"""What an env does with an action before it becomes a muscle control, read from the env itself.

In myosuite 3.x the hand envs (myoHandReorient*) take actions in [-1, 1] and map each through
``1 / (1 + exp(-5 (a - 0.5)))``; the leg envs take actions in [0, 1] and use them as controls. Muscle
activations follow controls (first-order dynamics), so an activation-space synergy must be sent through the
inverse of this map to reproduce its pattern. Rather than assume a family's map, :func:`probe_transform`
feeds a grid of actions through the env's own action mapping (``_apply_action``, which writes
``data.ctrl``) and identifies, per actuator, which of the known elementwise maps it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from sar.envs import env_id
from sar.errors import SarError

_GAIN = 5.0  # MyoSuite's muscle sigmoid: 1 / (1 + exp(-5 (a - 0.5)))
_PROBE_POINTS = 9
_MATCH_TOL = 1e-5  # MyoSuite computes the sigmoid in float32


def myosuite_sigmoid(action: np.ndarray) -> np.ndarray:
    """MyoSuite's ``normalize_act`` muscle map from action to control."""
    return 1.0 / (1.0 + np.exp(-_GAIN * (np.asarray(action, dtype=np.float64) - 0.5)))


def myosuite_sigmoid_inverse(control: np.ndarray) -> np.ndarray:
    """Inverse of :func:`myosuite_sigmoid` for controls strictly inside (0, 1)."""
    control = np.asarray(control, dtype=np.float64)
    return 0.5 - np.log(1.0 / control - 1.0) / _GAIN


@dataclass(frozen=True)
class ActionTransform:
    """Elementwise action -> control map of one env, per actuator: identity, affine, or MyoSuite sigmoid.

    ``sigmoid`` marks actuators whose control is ``myosuite_sigmoid(action)``; the others have
    ``control = scale * action + offset``. ``low`` / ``high`` are the env's action bounds.
    """

    sigmoid: np.ndarray
    scale: np.ndarray
    offset: np.ndarray
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def identity(cls, low: np.ndarray, high: np.ndarray) -> ActionTransform:
        low = np.asarray(low, dtype=np.float64)
        high = np.asarray(high, dtype=np.float64)
        return cls(np.zeros(low.shape, bool), np.ones_like(low), np.zeros_like(low), low, high)

    @property
    def is_identity(self) -> bool:
        return not self.sigmoid.any() and bool(np.all(self.scale == 1.0) and np.all(self.offset == 0.0))

    def to_control(self, action: np.ndarray) -> np.ndarray:
        """The control the env derives from ``action`` (clipped to the action bounds first, like the env)."""
        a = np.clip(np.asarray(action, dtype=np.float64), self.low, self.high)
        return np.where(self.sigmoid, myosuite_sigmoid(a), self.scale * a + self.offset)

    @property
    def control_low(self) -> np.ndarray:
        """Lowest control each actuator can reach from the action bounds."""
        return np.minimum(self.to_control(self.low), self.to_control(self.high))

    @property
    def control_high(self) -> np.ndarray:
        """Highest control each actuator can reach from the action bounds."""
        return np.maximum(self.to_control(self.low), self.to_control(self.high))

    def to_action(self, control: np.ndarray) -> np.ndarray:
        """The action whose control is ``control``, after clipping it into the reachable range."""
        c = np.clip(np.asarray(control, dtype=np.float64), self.control_low, self.control_high)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_sig = myosuite_sigmoid_inverse(np.clip(c, 1e-12, 1.0 - 1e-12))
            inv_aff = (c - self.offset) / np.where(self.scale == 0.0, 1.0, self.scale)
        return np.clip(np.where(self.sigmoid, inv_sig, inv_aff), self.low, self.high)


def probe_transform(env: gym.Env) -> ActionTransform:
    """Read ``env``'s action -> control map by feeding a grid of actions through its own mapping.

    Works for MyoSuite envs (which expose ``_apply_action`` writing ``data.ctrl``); for other MuJoCo envs
    (``data.ctrl = action``) the map is the identity. The env's ``data.ctrl`` is restored afterwards.

    Raises:
        TypeError: the action space is not a bounded Box.
        ValueError: an actuator's map is none of identity, affine or MyoSuite's sigmoid.
    """
    space = env.action_space
    if not isinstance(space, gym.spaces.Box) or not np.all(np.isfinite(space.low) & np.isfinite(space.high)):
        raise SarError(f"expected a bounded Box action space; got {space}")
    low = space.low.astype(np.float64)
    high = space.high.astype(np.float64)
    base = env.unwrapped
    apply = getattr(base, "_apply_action", None)
    data = getattr(base, "data", None)
    if apply is None or data is None:
        return ActionTransform.identity(low, high)

    grid = low + np.linspace(0.0, 1.0, _PROBE_POINTS)[:, None] * (high - low)
    saved = np.array(data.ctrl, copy=True)
    try:
        controls = []
        for row in grid:
            apply(row.astype(space.dtype))
            controls.append(np.array(data.ctrl, dtype=np.float64, copy=True))
    finally:
        data.ctrl[:] = saved
    ctrl = np.stack(controls)  # (points x actuators)
    if ctrl.shape[1] != low.size:
        raise SarError(f"env writes {ctrl.shape[1]} controls for {low.size} action dimensions")

    sig = np.all(np.abs(ctrl - myosuite_sigmoid(grid)) < _MATCH_TOL, axis=0)
    span = np.where(high > low, high - low, 1.0)
    scale = (ctrl[-1] - ctrl[0]) / span
    offset = ctrl[0] - scale * low
    affine = np.all(
        np.abs(ctrl - (scale * grid + offset)) < _MATCH_TOL * np.maximum(1.0, np.abs(ctrl)), axis=0
    )
    unknown = ~(sig | affine)
    if unknown.any():
        raise SarError(
            f"actuators {np.nonzero(unknown)[0].tolist()} of {env_id(env)} map actions "
            "to controls by a function sar does not know (not identity, affine or MyoSuite's sigmoid); "
            "use decoding='direct'"
        )
    scale = np.where(sig, 1.0, scale)
    offset = np.where(sig, 0.0, offset)
    # Exact identity where the probe says so, so that legs' decoding is bit-identical to 'direct'.
    ident = ~sig & (np.abs(scale - 1.0) < _MATCH_TOL) & (np.abs(offset) < _MATCH_TOL)
    scale = np.where(ident, 1.0, scale)
    offset = np.where(ident, 0.0, offset)
    return ActionTransform(sig, scale, offset, low, high)


def describe(transform: ActionTransform) -> str:
    """One line saying what the transform is, for logs."""
    n = transform.sigmoid.size
    n_sig = int(transform.sigmoid.sum())
    if transform.is_identity:
        return f"identity on {n} actuators"
    return f"MyoSuite sigmoid on {n_sig} of {n} actuators, affine on the rest"
