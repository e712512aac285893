"""Robots (sar.robots): the gymnasium-robotics shim on its failing call, the Shadow Hand variants, synergy
wrappers on robot action spaces (N and N + O actions, bounds that are not [-1, 1]), and the robot recipes'
smoke runs end to end, and gait analysis of walking policies."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from sar import SynergyActionWrapper, SynergyBasis, record_activations
from sar.activations import Probe
from sar.envs import make_env
from sar.gait import SETTLE_S, _summarise, analyse_gait, gait_model, gait_table
from sar.policies import random_policy
from sar.robots import HUMANOID, SHADOW_PLAY, SHADOW_REORIENT, SHADOW_VARIANTS, dense
from sar.robots.compat import _MujocoWithIntJointTypes, joint_type_check_fails
from sar.tasks import Metric, get_task

ROBOT_ENVS = (SHADOW_PLAY, *SHADOW_VARIANTS.values(), *SHADOW_REORIENT.values(), HUMANOID)


def test_the_shim_mends_get_joint_qpos_and_only_that(monkeypatch):
    import mujoco
    from gymnasium_robotics.utils import mujoco_utils

    make_env(SHADOW_PLAY).close()  # applies the shim where it is needed
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='free' type='free'/><geom size='.1'/></body>"
        "<body pos='1 0 0'><joint name='hinge' type='hinge'/><geom size='.1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    data.qpos[:] = np.arange(model.nq)
    if joint_type_check_fails():  # mujoco 4: the library as released fails on a hinge joint
        assert isinstance(mujoco_utils.mujoco, _MujocoWithIntJointTypes)
        with monkeypatch.context() as m:
            m.setattr(mujoco_utils, "mujoco", mujoco)
            with pytest.raises(AssertionError):
                mujoco_utils.get_joint_qpos(model, data, "hinge")
    assert mujoco_utils.get_joint_qpos(model, data, "free").tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert mujoco_utils.get_joint_qpos(model, data, "hinge").tolist() == [7]
    assert mujoco_utils.get_joint_qvel(model, data, "free").shape == (6,)
    mujoco_utils.set_joint_qpos(model, data, "hinge", 0.5)
    assert data.qpos[7] == 0.5
    # every other name is the real module's
    assert mujoco_utils.mujoco.mj_name2id is mujoco.mj_name2id
    assert mujoco_utils.mujoco.mjtJoint.mjJNT_HINGE == int(mujoco.mjtJoint.mjJNT_HINGE)


@pytest.mark.myosuite
def test_shadow_variants_change_only_the_object_and_target():
    import mujoco

    egg = make_env(SHADOW_PLAY).unwrapped
    for geometry, env_id in SHADOW_VARIANTS.items():
        env = make_env(env_id).unwrapped
        assert env.model.nbody == egg.model.nbody and env.model.nu == egg.model.nu == 20
        for name in ("object", "target"):
            kind = int(env.model.geom(name).type[0])
            assert kind == int(getattr(mujoco.mjtGeom, f"mjGEOM_{geometry.upper()}"))
        names = [env.model.geom(i).name for i in range(env.model.ngeom)]
        assert "object_hidden" not in names  # the egg-shaped visual inside the egg is gone
        others = [n for n in names if n not in ("object", "target")]
        assert np.array_equal(
            [env.model.geom(n).size for n in others], [egg.model.geom(n).size for n in others]
        )
        assert np.isclose(env.model.body("object").mass[0], egg.model.body("object").mass[0])  # the egg's
        # the library's EzPickle records only its own arguments; ours are kept too
        again = pickle.loads(pickle.dumps(env))
        assert again.geometry == geometry and again.model.geom("object").type[0] == kind
    assert pickle.loads(pickle.dumps(make_env(SHADOW_REORIENT["8"]).unwrapped)).objects[0][0] in (3, 4, 5, 6)


def test_dense_ids_are_named_as_gymnasium_robotics_names_its_own():
    assert dense(SHADOW_PLAY) == "HandManipulateEggRotateDense-v1"
    assert dense(SHADOW_REORIENT["100"]) == "sarShadowReorient100Dense-v0"
    for bad in (dense(SHADOW_PLAY), "no-version-here-", "Humanoid"):
        with pytest.raises(ValueError, match="not a sparse-reward Shadow Hand id"):
            dense(bad)
    from sar.experiments import get_recipe

    for name in ("shadowhand-transfer", "shadowhand-reorient"):  # both recipes train on the dense reward
        recipe = get_recipe(name)
        for env_id in (recipe.play_env, recipe.train_env, *recipe.zero_shot, *recipe.transfer_envs):
            assert "Dense-v" in env_id and get_task(env_id).metric is Metric.SUCCESS_FINAL


@pytest.mark.myosuite
@pytest.mark.parametrize("sparse", [SHADOW_PLAY, SHADOW_VARIANTS["cylinder"], SHADOW_REORIENT["8"]])
def test_dense_twins_reward_minus_the_rotation_distance_and_score_the_same(sparse):
    runs = {}
    for env_id in (sparse, dense(sparse)):
        env = make_env(env_id)
        env.reset(seed=5)
        env.action_space.seed(5)
        steps = []
        for _ in range(20):
            _obs, reward, _term, _trunc, info = env.step(env.action_space.sample())
            base = env.unwrapped
            _d_pos, d_rot = base._goal_distance(base._get_achieved_goal(), base.goal)
            steps.append((reward, float(d_rot), info["solved"]))
        runs[env_id] = steps
    sparse_steps, dense_steps = runs[sparse], runs[dense(sparse)]
    # the same episode (the same object, goal and motion): only the reward differs
    assert [s[1] for s in sparse_steps] == pytest.approx([s[1] for s in dense_steps])
    assert [s[2] for s in sparse_steps] == [s[2] for s in dense_steps]
    assert {r for r, *_ in sparse_steps} <= {-1.0, 0.0}
    assert [r for r, *_ in dense_steps] == pytest.approx([-d for _, d, _ in dense_steps])
    assert len({round(r, 6) for r, *_ in dense_steps}) > 10


@pytest.mark.myosuite
def test_videos_play_in_real_time_on_every_family():
    from sar.video import _stride

    # (env, control step): gymnasium-robotics steps 20 substeps of 2 ms; gymnasium's humanoid 5 of 3 ms;
    # MyoSuite 5 of 2 ms (frame_skip, no dt attribute)
    for env_id, dt in ((SHADOW_PLAY, 0.04), (HUMANOID, 0.015), ("myoHandReorient8-v0", 0.01)):
        stride, fps = _stride(make_env(env_id))
        assert stride * dt * fps == pytest.approx(1.0) and 24 <= fps <= 40, (env_id, stride, fps)


@pytest.mark.myosuite
def test_shadow_reorient_draws_an_object_per_episode_from_the_seed():
    from sar.robots.shadow import EGG_MASS, SCALE

    env = make_env(SHADOW_REORIENT["8"])
    base = env.unwrapped
    assert len(base.objects) == 8 and {t for t, _ in base.objects} == {3, 4, 5, 6}

    def draws(seed: int) -> list[int]:
        env.reset(seed=seed)
        out = []
        for _ in range(12):
            env.reset()
            gid = base.model.geom("object").id
            kind, size = base.objects[base.object_index]
            assert int(base.model.geom_type[gid]) == kind and np.allclose(base.model.geom_size[gid], size)
            assert np.isclose(base.model.body("object").mass[0], EGG_MASS)
            out.append(base.object_index)
        return out

    first = draws(3)
    assert first == draws(3) and first != draws(4) and len(set(first)) > 3
    # the paper's table scaled: MyoSuite's smallest pretraining box (1.7 cm half-size) x SCALE
    assert min(s[0] for t, s in base.objects if t == 6) == pytest.approx(0.017 * SCALE)
    assert len(make_env(SHADOW_REORIENT["100"]).unwrapped.objects) == 100


@pytest.mark.myosuite
def test_a_reset_keeps_its_object_through_the_librarys_retries(monkeypatch):
    from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import MujocoManipulateEnv

    env = make_env(SHADOW_REORIENT["100"]).unwrapped
    original, seen, fails = MujocoManipulateEnv._reset_sim, [], {"left": 0}

    def flaky(self):  # the object "fell off the palm" this many more times
        seen.append(self.object_index)
        ok = original(self)
        fails["left"] -= 1
        return ok and fails["left"] < 0

    monkeypatch.setattr(MujocoManipulateEnv, "_reset_sim", flaky)
    fails["left"] = 4
    env.reset(seed=0)
    assert len(seen) == 5 and len(set(seen)) == 1 and env.redraws == 0
    seen.clear()
    fails["left"] = env.REDRAW_AFTER + 1  # a shape that will not settle is replaced after 10 tries
    env.reset()
    assert len(seen) == env.REDRAW_AFTER + 2 and env.redraws == 1
    assert len(set(seen[: env.REDRAW_AFTER])) == 1


@pytest.mark.myosuite
@pytest.mark.parametrize("env_id", ROBOT_ENVS)
def test_robot_envs_step_with_n_and_n_plus_o_synergy_actions(env_id):
    # enough frames for FastICA: a random humanoid falls within ~20 steps, the hand's episodes are 100
    acts = record_activations(env_id, policy="random", episodes=40 if env_id == HUMANOID else 3, seed=0)
    assert acts.probe is Probe.ACTION
    env = make_env(env_id)
    space = env.action_space
    assert acts.frames.min() >= space.low.min() - 1e-6 and acts.frames.max() <= space.high.max() + 1e-6
    basis = SynergyBasis.fit(acts.frames, n_synergies=5, seed=0)
    for phi, dims in ((1.0, 5), (0.66, 5 + space.shape[0])):
        wrapped = SynergyActionWrapper(make_env(env_id), basis, phi=phi, decoding="direct")
        assert wrapped.action_space.shape == (dims,)
        obs, _ = wrapped.reset(seed=1)
        assert obs.shape == env.observation_space.shape  # the Shadow Hand's dict observation, flattened
        for _ in range(5):
            obs, _, terminated, truncated, info = wrapped.step(wrapped.action_space.sample())
            if terminated or truncated:
                break
        if env_id != HUMANOID:
            assert isinstance(info["solved"], bool) and "is_success" in info
        wrapped.close()
    env.close()


@pytest.mark.myosuite
def test_the_blend_keeps_the_humanoids_torques_inside_their_bounds():
    class Received(gym.Wrapper):
        def step(self, action):
            self.last = np.array(action)
            return self.env.step(action)

    acts = record_activations(HUMANOID, policy="random", episodes=40, seed=0)
    basis = SynergyBasis.fit(acts.frames, n_synergies=8, seed=0)
    inner = Received(make_env(HUMANOID))
    low, high = inner.action_space.low, inner.action_space.high
    assert np.allclose(low, -0.4) and np.allclose(high, 0.4)
    env = SynergyActionWrapper(inner, basis, phi=0.66, decoding="direct")
    env.reset(seed=0)
    seen = []
    for action in (np.ones(env.action_space.shape), -np.ones(env.action_space.shape)):
        env.step(action.astype(np.float32))
        seen.append(inner.last)
    seen = np.array(seen)
    assert np.all(seen >= low - 1e-9) and np.all(seen <= high + 1e-9)
    # a_O = +-1 is the bound itself: the task-specific half maps [-1, 1] onto [low, high]
    task = np.zeros(env.action_space.shape, np.float32)
    task[8:] = 1.0
    env.phi = 0.0
    env.step(task)
    assert np.allclose(inner.last, high)
    env.close()


def _gait(left, right, fell=False):
    t = np.arange(len(left))
    contacts = np.stack([left, right], axis=1)
    return _summarise(contacts, 0.01 * t, np.zeros(len(t)), np.zeros((len(t), 0)), dt=0.015, fell=fell)


def test_gait_numbers_of_known_contact_patterns():
    t = np.arange(200)
    # walking: left down for [0, 50) and [100, 150), right for [50, 100) and [150, 200); 1 cm per step
    left = (t // 50) % 2 == 0
    walk = _gait(left, ~left)
    assert walk.steps == 3  # touchdowns at 50 (right), 100 (left), 150 (right); the first contact is not one
    assert walk.cadence_spm == pytest.approx(80.0)  # one step per 50 steps of 15 ms
    assert walk.step_length_m == pytest.approx(0.5) and walk.step_length_cv == pytest.approx(0.0)
    assert walk.alternation == 1.0 and walk.flight == 0.0 and walk.stance == (0.5, 0.5)
    assert walk.speed_mps == pytest.approx(0.01 / 0.015)
    # hopping on the left foot: alternation 0, flight between the hops
    hop = _gait((t // 25) % 2 == 0, np.zeros(200, bool), fell=True)
    assert hop.steps == 3 and hop.alternation == 0.0 and hop.flight == pytest.approx(0.5)
    # both feet landing together are one touchdown, and not an alternation
    both = (t // 25) % 2 == 0
    jump = _gait(both, both)
    assert jump.steps == 3 and jump.alternation == 0.0 and jump.step_length_m == pytest.approx(0.5)
    # the start's drop (no contact for 10 steps) is not flight, and a 2-step bounce is not a step
    dropped = left.copy()
    dropped[:10] = False
    dropped[20:22] = False
    late = _gait(dropped, ~left & (t >= 10))
    assert late.steps == 3 and late.flight == 0.0 and late.stance[0] == pytest.approx(90 / 190)
    row = gait_table({"walk": [walk], "hop": [hop]})[1]
    assert row["fell"] == 1 and row["averaged"] == 1 and np.isnan(row["arm_swing_rad"])
    assert gait_table({"both": [walk, hop]})[0]["averaged"] == 1  # the fallen episode is left out


def test_gait_of_real_humanoid_rollouts_and_unknown_envs():
    with pytest.raises(ValueError, match="gait analysis knows Humanoid"):
        gait_model("myoLegWalk-v0")
    env = make_env(HUMANOID)
    (episode,) = analyse_gait(random_policy(env.action_space, 0), env, episodes=1, seed=0)
    env.close()
    assert episode.fell and 2 <= episode.length < 1000  # a random humanoid falls within a few dozen steps
    assert len(episode.contacts[0]) == len(episode.contacts[1]) == episode.length
    assert not (episode.contacts[0][0] or episode.contacts[1][0])  # it starts a little above the floor
    assert any(episode.contacts[0]) or any(episode.contacts[1])  # and lands
    assert np.isfinite(episode.tilt_deg) and len(episode.arm_swing_rad) == 2
    assert episode.length * 0.015 < SETTLE_S and np.isnan(episode.arm_swing_rad).all()  # too short to swing
    # a time limit is not a fall
    short = gym.make(HUMANOID, max_episode_steps=10)
    (cut,) = analyse_gait(lambda _obs: np.zeros(17), short, episodes=1)
    short.close()
    assert cut.length == 10 and not cut.fell and not cut.unstable


def _video(run, out, width: int, height: int) -> subprocess.CompletedProcess:
    """`sar video` of one episode of ``run``, which must succeed."""
    done = subprocess.run(
        [sys.executable, "-m", "sar.cli", "video", str(run), "-o", str(out), "--episodes", "1",
         "--width", str(width), "--height", str(height)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return done


@pytest.mark.myosuite
@pytest.mark.slow
@pytest.mark.parametrize(
    ("recipe", "methods", "runs"),
    [
        ("humanoid", "sar,e2e", ("sar", "e2e")),
        ("shadowhand-transfer", "sar,e2e", ("sar", "e2e", "transfer/sarShadowCylinderRotateDense-v0/sar")),
        ("shadowhand-reorient", "sar,e2e", ("sar", "e2e")),
    ],
)
def test_robot_recipes_run_at_the_smoke_preset(recipe, methods, runs, tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "sar.cli", "run", recipe, "--preset", "smoke", "--methods", methods,
         "--out", str(tmp_path), "--jobs", "2"],
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    seed = tmp_path / recipe / "smoke" / "seed0"
    fit = json.loads((seed / "synergies" / "fit.json").read_text())
    assert fit["n_synergies"] == (8 if recipe == "humanoid" else 10)
    for run in runs:
        assert json.loads((seed / run / "done.json").read_text())["num_timesteps"] > 0
        assert list((seed / run / "eval").glob("*.json"))
    basis = SynergyBasis.load(seed / "sar" / "synergies.npz")
    assert basis.n_muscles == (17 if recipe == "humanoid" else 20)
    assert (tmp_path / recipe / "smoke" / "summary.csv").is_file()
    if recipe == "humanoid":
        figure, numbers = tmp_path / "gait.png", tmp_path / "gait.json"
        done = subprocess.run(
            [sys.executable, "-m", "sar.cli", "gait", str(seed / "sar"), str(seed / "e2e"), "-o", str(figure),
             "--episodes", "2", "--json", str(numbers)],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        assert figure.stat().st_size > 0 and "SAR-RL (seed0/sar)" in done.stdout
        gait = json.loads(numbers.read_text())
        assert [row["run"] for row in gait["mean"]] == ["SAR-RL (seed0/sar)", "RL-E2E (seed0/e2e)"]
        assert all(len(episodes) == 2 for episodes in gait["episodes"].values())
        assert all(np.isfinite(row["tilt_deg"]) and row["episodes"] == 2 for row in gait["mean"])
        twice = subprocess.run(
            [sys.executable, "-m", "sar.cli", "gait", str(seed / "sar"), str(seed / "sar"), "-o", "g.png"],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert twice.returncode == 2 and "given twice" in twice.stderr
        # gymnasium's MujocoEnv leaves a 480 x 480 offscreen buffer: a taller or wider video grows it
        video = tmp_path / "humanoid.mp4"
        done = _video(seed / "sar", video, 704, 528)
        assert video.stat().st_size > 0 and "(returns " in done.stdout  # a humanoid is scored by return
    if recipe == "shadowhand-reorient":  # the camera finds the Shadow Hand's object, and the goal beside it
        import imageio.v3 as iio

        video = tmp_path / "reorient.mp4"
        done = _video(seed / "sar", video, 160, 128)
        assert "at 25.0 fps" in done.stdout and "solved at the end" in done.stdout  # 40 ms control steps
        frames = iio.imread(video, plugin="FFMPEG")
        assert len(frames) > 100 and all(frame.std() > 20 for frame in frames[::10])  # never a blank wall
