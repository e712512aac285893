"""SAR as an action space: the policy acts in [-1, 1]^(N [+ O]) and the env receives the blended action.

Paper, Sec. "Behavior Acquisition with SAR" and Fig. "Policy architecture": the first N action entries
are synergistic (decoded by SAR), the next O task-specific, and ``a* = phi SAR(a_N) + (1 - phi) a_O``.
With ``phi = 1`` (MyoLegs) only the N synergistic entries exist.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from sar.actuation import ActionTransform, probe_transform
from sar.errors import SarError
from sar.synergies import Decoding, Space, SynergyBasis, as_enum


def check_phi(phi: Any) -> float:
    """Return ``phi`` as a float in [0, 1], or raise ``ValueError``."""
    try:
        value = float(phi)
    except (TypeError, ValueError):
        raise SarError(f"phi must be a number in [0, 1]; got {phi!r}") from None
    if not 0.0 <= value <= 1.0:  # also rejects NaN
        raise SarError(f"phi must lie in [0, 1]; got {phi!r}")
    return value


def unit_to_bounds(a: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map ``a`` in [-1, 1] affinely onto [low, high] (identity when the bounds are [-1, 1])."""
    return low + (np.asarray(a, dtype=np.float64) + 1.0) * 0.5 * (high - low)


def blend(
    synergy_action: np.ndarray,
    task_action: np.ndarray,
    phi: float,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """The paper's blend ``a* = phi a_SAR + (1 - phi) a_O``, clipped to the env's action bounds.

    Args:
        synergy_action: SAR(a_N) already expressed as an env action (..., O).
        task_action: the policy's task-specific entries a_O in [-1, 1] (..., O), mapped onto [low, high].
        phi: weight of the synergistic pathway in [0, 1].
        low, high: the env's action bounds (O,).
    """
    mixed = phi * np.asarray(synergy_action, dtype=np.float64) + (1.0 - phi) * unit_to_bounds(
        task_action, low, high
    )
    return np.clip(mixed, low, high)


class SynergyActionWrapper(gym.ActionWrapper):
    """Act in synergy space: actions are ``[a_N]`` (``phi == 1``) or ``[a_N, a_O]`` (``phi < 1``), in [-1, 1].

    Args:
        env: an env with a bounded Box action space of dimension ``basis.n_muscles``.
        basis: the fitted :class:`SynergyBasis`.
        phi: weight of SAR in the blend, in [0, 1]; can be changed later (``wrapper.phi = 0.4``).
        decoding: override ``basis.decoding`` (e.g. 'direct' for the reference tutorial's behaviour).
        task_specific: whether the action has the O task-specific entries; default ``phi < 1``. Set it
            to True with ``phi = 1`` to keep an N + O action whose a_O is ignored until phi is lowered.
    """

    def __init__(
        self,
        env: gym.Env,
        basis: SynergyBasis,
        phi: float = 1.0,
        *,
        decoding: Decoding | str | None = None,
        task_specific: bool | None = None,
    ) -> None:
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise SarError(f"SynergyActionWrapper needs a 1-D Box action space; got {space}")
        if not np.all(np.isfinite(space.low) & np.isfinite(space.high)):
            raise SarError("SynergyActionWrapper needs finite action bounds to blend and clip")
        if not isinstance(basis, SynergyBasis):
            raise TypeError(f"basis must be a SynergyBasis; got {type(basis).__name__}")
        if basis.n_muscles != space.shape[0]:
            raise SarError(
                f"the basis has {basis.n_muscles} muscles but the env's action has {space.shape[0]} "
                "dimensions; fit the basis on activations of this env family"
            )
        self.basis = basis
        self.decoding: Decoding = as_enum(Decoding, decoding or basis.decoding, "decoding")
        if basis.space is Space.ACTION and self.decoding is Decoding.INVERSE:
            raise SarError("an action-space basis decodes to actions already; use decoding='direct'")
        self._phi = check_phi(phi)
        self.task_specific = bool(self._phi < 1.0 if task_specific is None else task_specific)
        if self._phi < 1.0 and not self.task_specific:
            raise SarError(f"phi={self._phi} < 1 needs the task-specific entries; set task_specific=True")
        self.low = space.low.astype(np.float64)
        self.high = space.high.astype(np.float64)
        self.transform: ActionTransform | None = (
            probe_transform(env) if self.decoding is Decoding.INVERSE else None
        )
        n, o = basis.n_synergies, space.shape[0]
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n + o if self.task_specific else n,), np.float32)
        self._usage, self._usage_steps = np.zeros(n), 0

    def take_usage(self) -> np.ndarray | None:
        """Mean |a_N| per synergy over the steps since the last call (None if none), and reset: how much
        the policy uses each synergy (paper, figure "Relative contribution of synergies")."""
        usage = self._usage / self._usage_steps if self._usage_steps else None
        self._usage, self._usage_steps = np.zeros(self.basis.n_synergies), 0
        return usage

    @property
    def phi(self) -> float:
        """Weight of the synergistic pathway; settable on a live wrapper (paper, retroactive phi)."""
        return self._phi

    @phi.setter
    def phi(self, value: float) -> None:
        value = check_phi(value)
        if value < 1.0 and not self.task_specific:
            raise SarError(
                "this wrapper was built with N-dimensional actions (phi=1); build it with task_specific=True "
                "to lower phi later"
            )
        self._phi = value

    def synergy_action(self, z: np.ndarray) -> np.ndarray:
        """SAR(a_N) as an env action: the decoded point, through the inverse actuation map by default."""
        decoded = self.basis.decode(np.clip(z, -1.0, 1.0))
        if self.transform is not None:
            return self.transform.to_action(decoded)
        return decoded

    def action(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise SarError(f"action must have shape {self.action_space.shape}; got {a.shape}")
        n = self.basis.n_synergies
        self._usage += np.abs(np.clip(a[:n], -1.0, 1.0))
        self._usage_steps += 1
        sar = self.synergy_action(a[:n])
        if self.task_specific:
            out = blend(sar, np.clip(a[n:], -1.0, 1.0), self._phi, self.low, self.high)
        else:
            out = np.clip(sar, self.low, self.high)
        return out.astype(self.env.action_space.dtype)
