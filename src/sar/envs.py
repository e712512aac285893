"""Making envs: MyoSuite's ids are registered on first use, and an unknown id fails with one clear line."""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import gymnasium as gym

from sar.errors import SarError

# Messages MuJoCo's C library prints that say nothing to a sar user: MyoSuite 3.0 compiles every model
# from specs with an empty prefix.
_QUIET_MUJOCO = ("Attaching a spec with an empty prefix",)


def _mujoco_warning(message: str) -> None:
    if not any(text in message for text in _QUIET_MUJOCO):
        sys.stderr.write(f"MuJoCo warning: {message.strip()}\n")


def route_mujoco_warnings() -> None:
    """Send MuJoCo's C-level warnings through :func:`_mujoco_warning` (stderr, known noise dropped).

    Process-wide, and also stops MuJoCo writing MUJOCO_LOG.TXT into the working directory; called by
    :func:`make_env`, never at import. Instability warnings ("Nan, Inf or huge value in QACC") still show.
    """
    import mujoco

    if mujoco.get_mju_user_warning() is not _mujoco_warning:
        mujoco.set_mju_user_warning(_mujoco_warning)


def env_id(env: gym.Env) -> str:
    """The registered id of ``env``, or its class name."""
    return env.spec.id if env.spec is not None else type(env.unwrapped).__name__


def make_env(name: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make(name)``, registering MyoSuite's ``myo*`` ids (and gymnasium-robotics' for a Shadow
    Hand id, with its mujoco 4 shim) first; a goal-based robot env comes with its dict observation flattened
    and ``info['solved']`` from ``is_success`` (:func:`sar.robots.adapt`).

    Raises:
        ValueError: the id is not registered (the message names it).
    """
    import myosuite  # noqa: F401  (importing registers the myo* ids)

    from sar import robots

    robots.prepare(name)
    route_mujoco_warnings()
    with warnings.catch_warnings():
        # MyoSuite 3.0 compiles its models from specs and warns about an empty prefix on every make.
        warnings.filterwarnings("ignore", message="Attaching a spec with an empty prefix")
        try:
            return robots.adapt(gym.make(name, **kwargs))
        except gym.error.Error as exc:
            raise SarError(f"cannot make env {name!r}: {exc}") from exc


def check_env_id(name: str) -> str:
    """``name`` if gymnasium knows it (MyoSuite ids registered first), else a ValueError naming close ones."""
    import difflib

    import myosuite  # noqa: F401  (importing registers the myo* ids)

    from sar import robots

    robots.prepare(name)
    if name in gym.registry:
        return name
    close = difflib.get_close_matches(name, list(gym.registry), n=5, cutoff=0.6)
    from sar.tasks import TASKS

    hint = f"did you mean {', '.join(close)}?" if close else f"paper tasks: {', '.join(TASKS)}"
    raise SarError(f"unknown env id {name!r}; {hint}")


@contextmanager
def opened(env: gym.Env | str, **kwargs: Any) -> Iterator[gym.Env]:
    """Use ``env`` as given, or make it from an id and close it afterwards."""
    if not isinstance(env, str):
        yield env
        return
    made = make_env(env, **kwargs)
    try:
        yield made
    finally:
        made.close()
