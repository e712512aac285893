"""RealWorldObjs: the 8 real-object meshes, their registration, and the envs on real MyoSuite."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sar  # noqa: F401  (registers the ids)
from sar.realobjs import REAL_OBJECTS, SET_ENV_ID, env_objects
from sar.realobjs.catalog import EXTENT_RANGE, get_object
from sar.realobjs.meshes import data_root, load_meshes, mesh_path


def test_the_set_has_8_distinct_objects_sized_like_the_reorient_objects():
    assert len(REAL_OBJECTS) == 8
    assert len({o.name for o in REAL_OBJECTS}) == len({o.env_id for o in REAL_OBJECTS}) == 8
    for obj in REAL_OBJECTS:
        assert EXTENT_RANGE[0] <= obj.extent <= EXTENT_RANGE[1], obj.name
        assert obj.origin  # where it comes from is recorded
    with pytest.raises(ValueError, match="unknown real object 'cup'; choose from mug, duck"):
        get_object("cup")


def test_meshes_are_found_in_the_installed_pybullet_package_not_a_local_path():
    import importlib.metadata

    root = data_root()
    installed = {Path(str(f)).parts[0] for f in importlib.metadata.files("pybullet") or ()}
    assert "pybullet_data" in installed  # the folder ships in the wheel
    for obj in REAL_OBJECTS:
        path = mesh_path(obj)
        assert path.is_file() and root in path.parents


def test_processed_meshes_are_convex_scaled_centred_and_deterministic():
    import trimesh

    for obj in REAL_OBJECTS:
        meshes = load_meshes(obj.name)
        hull = trimesh.Trimesh(meshes.hull_vertices, meshes.hull_faces)
        assert hull.is_convex and hull.is_watertight, obj.name
        assert len(meshes.hull_vertices) <= 110  # decimated: cheap contacts
        assert len(meshes.visual_faces) <= 2000
        assert np.max(meshes.extents) == pytest.approx(obj.extent, rel=0.01)  # decimation moves it <1%
        assert np.max(np.ptp(meshes.hull_vertices, axis=0)) == pytest.approx(obj.extent, rel=1e-6)
        np.testing.assert_allclose(hull.center_mass, 0.0, atol=1e-3)  # body frame at the centre of mass
        assert meshes.half_length > 0.005
    first = load_meshes("duck")
    load_meshes.cache_clear()
    again = load_meshes("duck")
    assert first is not again
    np.testing.assert_array_equal(first.hull_vertices, again.hull_vertices)
    np.testing.assert_array_equal(first.visual_faces, again.visual_faces)


def test_import_sar_registers_the_ids_quietly_and_loads_nothing():
    code = (
        "import sys, gymnasium as gym, sar\n"
        "ids = [i for i in gym.registry if i.startswith('sarHandReorient')]\n"
        "heavy = [m for m in ('mujoco', 'myosuite', 'trimesh', 'sar.realobjs.env') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "sys.stderr.write(str(len(ids)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "" and done.stderr == "9"  # the set and one id per object; nothing printed
    assert set(env_objects()) == {SET_ENV_ID, *(o.env_id for o in REAL_OBJECTS)}
    assert gym.spec(SET_ENV_ID).max_episode_steps == 50


@pytest.mark.myosuite
@pytest.mark.parametrize("obj", REAL_OBJECTS, ids=lambda o: o.name)
def test_each_object_simulates_50_random_steps_without_instability(obj):
    import mujoco

    from sar.envs import make_env
    from sar.realobjs.catalog import MASS

    env = make_env(obj.env_id)
    unwrapped = env.unwrapped
    warned = {mujoco.mjtWarning.mjWARN_BADQACC: 0, mujoco.mjtWarning.mjWARN_CONTACTFULL: 0}

    def count_warnings() -> None:  # before every reset: mj_resetData clears the counters
        for kind in warned:
            warned[kind] += unwrapped.data.warning[kind].number

    try:
        for seed in (0, 1):
            obs, _ = env.reset(seed=seed)
            env.action_space.seed(seed)
            steps = 0
            while steps < 50:
                # the object body carries the Reorient objects' 1.2 kg (plus its 1 g hidden holder)
                assert unwrapped.model.body_subtreemass[unwrapped.obj_bid] == pytest.approx(MASS, abs=2e-3)
                obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
                steps += 1
                assert np.isfinite(obs).all() and np.isfinite(reward)
                if terminated or truncated:  # dropped: a new episode, as in the Reorient family
                    count_warnings()
                    env.reset()
            count_warnings()
        assert warned == {kind: 0 for kind in warned}
    finally:
        env.close()


@pytest.mark.myosuite
def test_shapes_episode_length_and_signals_equal_reorient100s():
    from sar.envs import make_env

    reference = make_env("myoHandReorient100-v0")
    reference.reset(seed=0)
    *_, reference_info = reference.step(reference.action_space.sample())
    for env_id in (SET_ENV_ID, REAL_OBJECTS[0].env_id):
        env = make_env(env_id)
        try:
            assert env.observation_space == reference.observation_space  # 200
            assert env.action_space == reference.action_space  # 39 in [-1, 1]
            assert env.spec.max_episode_steps == reference.spec.max_episode_steps == 50
            assert env.unwrapped.obs_keys == reference.unwrapped.obs_keys
            assert env.unwrapped.rwd_keys_wt == reference.unwrapped.rwd_keys_wt
            env.reset(seed=0)
            *_, info = env.step(env.action_space.sample())
            assert set(info) == set(reference_info) and "solved" in info
        finally:
            env.close()
    reference.close()


@pytest.mark.myosuite
def test_the_object_sequence_is_fixed_by_the_seed():
    from sar.envs import make_env

    def sequence(seed: int) -> tuple[list[str], np.ndarray]:
        env = make_env(SET_ENV_ID)
        obs, _ = env.reset(seed=seed)
        names = [env.unwrapped.object_name]
        for _ in range(11):
            env.reset()
            names.append(env.unwrapped.object_name)
        env.close()
        return names, obs

    (a, obs_a), (b, obs_b), (c, _) = sequence(3), sequence(3), sequence(4)
    assert a == b and a != c
    np.testing.assert_array_equal(obs_a, obs_b)
    assert len(set(a)) >= 4  # drawn from the whole set


@pytest.mark.myosuite
def test_a_reorient100_policy_runs_on_the_real_objects_unchanged():
    from sar.agents import Agent, AgentConfig, make_vec_env
    from sar.envs import make_env
    from sar.evaluate import evaluate

    cfg = AgentConfig(learning_starts=50, n_envs=1, buffer_size=500, net_arch=(32, 32))
    agent = Agent.create(cfg, make_vec_env([lambda: make_env("myoHandReorient100-v0")], cfg), seed=0)
    agent.model.learn(100)  # a (barely) trained Reorient100 policy, its normaliser included
    result = evaluate(agent.policy(), SET_ENV_ID, episodes=4, seed=0)
    assert result.metric == "success" and len(result.episodes) == 4
    assert all(1 <= e.length <= 50 for e in result.episodes)  # ended by a drop or by the 50-step limit


@pytest.mark.myosuite
def test_exactly_the_drawn_object_is_present_and_starts_no_deeper_than_myosuites():
    import mujoco

    from sar.envs import make_env
    from sar.realobjs.env import _START_DEPTH

    env = make_env(SET_ENV_ID)
    unwrapped = env.unwrapped
    model, data = unwrapped.model, unwrapped.data
    seen = set()
    for seed in range(12):
        env.reset(seed=seed)
        present = [ids for ids in unwrapped._ids if model.geom_contype[ids.hull]]
        assert [ids.name for ids in present] == [unwrapped.object_name]
        for ids in unwrapped._ids:
            on = ids.name == unwrapped.object_name
            assert (model.body_mass[ids.body] > 0) == on and (model.geom_rgba[ids.visual, 3] > 0) == on
        own = {ids.body for ids in unwrapped._ids} | {unwrapped.obj_bid}
        hand = [g for g in range(model.ngeom) if model.geom_contype[g] and model.geom_bodyid[g] not in own]
        start = min(mujoco.mj_geomDistance(model, data, present[0].hull, g, 0.05, None) for g in hand)
        assert start >= -_START_DEPTH - 1e-3
        seen.add(unwrapped.object_name)
    assert len(seen) >= 4
    env.close()
