"""MyoLegs tasks that MyoSuite does not register: the paper's diagonal walk.

Paper, Sec. "SAR enables robust locomotion": SAR is transferred to "a directionality change environment
(i.e., a diagonal walk)". ``sarLegWalkDiagonal-v0`` is myoLegWalk-v0 made from MyoSuite's own entry point
and registered kwargs, with only its target velocity turned by 45 degrees from the forward axis towards +x,
at the same speed (1.2 m/s): ``target_x_vel = target_y_vel = 1.2 / sqrt(2)``. Those axes are MyoSuite's
velocity's, which is minus the world's (:func:`sar.evaluate._walk_direction`): the body faces world -y and
the diagonal is forward and to the model's right, along world (-1, -1) / sqrt(2).
The rest of the task (the body's reference orientation, the fall rule, the reward weights, 1000 steps) is
myoLegWalk-v0's, so the body keeps facing forward and the velocity reward asks it to move diagonally.
Distance is measured along the target direction, as for every walking task
(:func:`sar.evaluate.walked_distance`).
"""

from __future__ import annotations

import math
from typing import Any

DIAGONAL_ENV_ID = "sarLegWalkDiagonal-v0"
BASE_ENV_ID = "myoLegWalk-v0"
ANGLE_DEG = 45.0
"""Angle between the diagonal walk's target velocity and myoLegWalk-v0's (+y in MyoSuite's velocity:
forward)."""


def target_velocity(speed: float, angle_deg: float = ANGLE_DEG) -> tuple[float, float]:
    """(x, y) of a target velocity of ``speed`` turned ``angle_deg`` from +y towards +x."""
    angle = math.radians(angle_deg)
    return speed * math.sin(angle), speed * math.cos(angle)


def make_diagonal_walk(**overrides: Any) -> Any:
    """The entry point of :data:`DIAGONAL_ENV_ID`: myoLegWalk-v0's class and registered kwargs (MyoSuite
    writes its patched model file at import, so they are read when the env is made, not copied)."""
    import gymnasium as gym
    import myosuite  # noqa: F401  (registers myoLegWalk-v0)
    from gymnasium.envs.registration import load_env_creator

    base = gym.spec(BASE_ENV_ID)
    kwargs = dict(base.kwargs)
    speed = math.hypot(kwargs.get("target_x_vel", 0.0), kwargs.get("target_y_vel", 1.2))
    kwargs["target_x_vel"], kwargs["target_y_vel"] = target_velocity(speed)
    kwargs.update(overrides)
    return load_env_creator(base.entry_point)(**kwargs)


def register() -> None:
    """Register :data:`DIAGONAL_ENV_ID` with gymnasium (idempotent; loads nothing)."""
    import gymnasium as gym

    if DIAGONAL_ENV_ID not in gym.registry:
        gym.register(id=DIAGONAL_ENV_ID, entry_point=make_diagonal_walk, max_episode_steps=1000)
