"""The diagonal walk (sar.legs): myoLegWalk-v0 with its target velocity turned by 45 degrees."""

from __future__ import annotations

import math

import mujoco
import pytest

from sar.legs import DIAGONAL_ENV_ID, target_velocity

pytestmark = pytest.mark.core  # needs only the core install (README, Install)


def test_the_target_velocity_keeps_its_speed_and_turns_45_degrees():
    x, y = target_velocity(1.2)
    assert math.hypot(x, y) == pytest.approx(1.2) and x == pytest.approx(y)
    assert target_velocity(1.2, 0.0) == pytest.approx((0.0, 1.2))


def _moved_straight_ahead(env_id: str, metres: float) -> float:
    """Distance scored for the body carried ``metres`` along world -y, the way myoLegWalk-v0's model faces
    and its velocity reward asks it to go (tests/test_distances.py)."""
    from sar.envs import make_env
    from sar.evaluate import _com_xy, walked_distance

    env = make_env(env_id)
    env.reset(seed=0)
    base = env.unwrapped
    start = _com_xy(env)
    base.data.qpos[1] -= metres  # the root free joint's y: the whole body moves, nothing else changes
    mujoco.mj_forward(base.model, base.data)
    distance = walked_distance(env, start)
    env.close()
    return distance


@pytest.mark.myosuite
def test_walking_straight_ahead_scores_cos_45_of_the_distance_on_the_diagonal():
    assert _moved_straight_ahead("myoLegWalk-v0", 1.0) == pytest.approx(1.0, abs=1e-9)
    assert _moved_straight_ahead(DIAGONAL_ENV_ID, 1.0) == pytest.approx(math.cos(math.radians(45)), abs=1e-9)


@pytest.mark.myosuite
def test_the_diagonal_walk_is_myosuites_walk_but_for_its_target_velocity():
    import gymnasium as gym

    from sar.envs import make_env
    from sar.tasks import get_task

    diagonal, walk = make_env(DIAGONAL_ENV_ID), make_env("myoLegWalk-v0")
    assert type(diagonal.unwrapped) is type(walk.unwrapped)
    assert diagonal.observation_space == walk.observation_space and diagonal.action_space == walk.action_space
    assert diagonal.spec.max_episode_steps == gym.spec("myoLegWalk-v0").max_episode_steps == 1000
    d, w = diagonal.unwrapped, walk.unwrapped
    assert (d.target_x_vel, d.target_y_vel) == pytest.approx(target_velocity(1.2))
    assert (w.target_x_vel, w.target_y_vel) == (0.0, 1.2)
    assert (d.min_height, d.max_rot, d.hip_period) == (w.min_height, w.max_rot, w.hip_period)
    assert get_task("walk-diagonal").env_id == DIAGONAL_ENV_ID
    diagonal.close()
    walk.close()


@pytest.mark.myosuite
def test_an_episode_that_breaks_the_simulation_keeps_what_it_walked_and_gets_no_credit_above_zero():
    import numpy as np

    from sar.envs import make_env
    from sar.evaluate import _com_xy, episode_seed, evaluate, walked_distance

    env = make_env("myoLegWalk-v0")
    zeros = np.zeros(env.action_space.shape[0])
    steps = {"n": 0}

    def act(_obs):  # no activation: the body sags (and falls at step 21); before that, an unphysical
        steps["n"] += 1  # jump MuJoCo does not flag, then a blow-up it does
        if steps["n"] == 11:
            env.unwrapped.data.qpos[1] -= 1e5
        if steps["n"] == 13:
            env.unwrapped.data.qvel[:] = 1e11
        return zeros

    result = evaluate(act, env, 1, 0)
    (record,) = result.episodes
    assert record.unstable and record.length == 12
    env.reset(seed=episode_seed(0, 0))  # the same episode's first 10 steps, undisturbed
    start = _com_xy(env)
    for _ in range(10):
        env.step(zeros)
    walked = walked_distance(env, start)
    assert walked != 0 and record.distance == walked  # what it walked before the jump, not 0, not 1e5
    # no credit for distance: 0 m, or what it walked if that was backwards (never more than walking back)
    assert result.values("distance")[0] == min(0.0, walked)
    env.close()
