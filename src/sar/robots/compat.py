"""A compatibility shim for gymnasium-robotics 1.4.2 on mujoco 4 (docs/robots.md has the upstream report).

``gymnasium_robotics.utils.mujoco_utils.get_joint_qpos`` (and ``get_joint_qvel``, ``set_joint_qpos``,
``set_joint_qvel``) read a joint's type as ``model.jnt_type[i]``, a numpy integer, and check it with
``joint_type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)``. mujoco 4's enums compare
unequal to numpy integers from their own side (``enum == np.int32(3)`` is False; ``in`` tests that side),
so every Shadow Hand reset fails with an AssertionError. The shim gives that one module a view of
``mujoco`` in which ``mjtJoint`` holds the joint types as plain ints, which compare equal to numpy integers
either way; every other name is the real module's. It is applied only when the comparison fails.
"""

from __future__ import annotations

import contextlib
import io
import sys
import types
from typing import Any

JOINT_TYPES = ("mjJNT_FREE", "mjJNT_BALL", "mjJNT_SLIDE", "mjJNT_HINGE")


def joint_type_check_fails() -> bool:
    """Whether ``numpy integer in (mjtJoint member, ...)`` is False for an equal value (mujoco >= 4)."""
    import mujoco
    import numpy as np

    hinge = mujoco.mjtJoint.mjJNT_HINGE
    return np.int32(int(hinge)) not in (hinge,)


class _MujocoWithIntJointTypes(types.ModuleType):
    """The ``mujoco`` module, except ``mjtJoint``: its joint types as ints."""

    def __init__(self, real: types.ModuleType) -> None:
        super().__init__(real.__name__)
        self._real = real
        self.mjtJoint = types.SimpleNamespace(**{n: int(getattr(real.mjtJoint, n)) for n in JOINT_TYPES})

    def __getattr__(self, name: str) -> Any:
        return getattr(self._real, name)


def patch_gymnasium_robotics() -> bool:
    """Apply the shim if this mujoco needs it; returns whether it is in place. Idempotent."""
    import mujoco
    from gymnasium_robotics.utils import mujoco_utils

    if isinstance(mujoco_utils.mujoco, _MujocoWithIntJointTypes):
        return True
    if not joint_type_check_fails():
        return False
    mujoco_utils.mujoco = _MujocoWithIntJointTypes(mujoco)
    return True


_NOTICE = "AdroitHand"
"""gymnasium-robotics 1.4.2 prints a notice about the Adroit hand's rewards at import (its Farama
notifications); sar uses no Adroit env, so that line is dropped and anything else is passed on."""


def import_gymnasium_robotics() -> types.ModuleType:
    """``import gymnasium_robotics`` (which registers its ids) without its Adroit notice, with the shim."""
    text = io.StringIO()
    try:
        with contextlib.redirect_stderr(text):
            import gymnasium_robotics
    finally:  # what it printed is passed on, also when the import fails
        for line in text.getvalue().splitlines():
            if line.strip() and _NOTICE not in line:
                print(line, file=sys.stderr)
    patch_gymnasium_robotics()
    return gymnasium_robotics
