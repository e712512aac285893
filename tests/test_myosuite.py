"""On real MyoSuite envs: activation recording, the wrapped envs, and what the decoding does to muscles."""

from __future__ import annotations

import functools
import warnings

import gymnasium as gym
import numpy as np
import pytest

from sar import Probe, SynergyActionWrapper, SynergyBasis, probe_for, record_activations
from sar.actuation import myosuite_sigmoid
from sar.envs import make_env
from sar.synergies import SynergyFitWarning

pytestmark = [pytest.mark.myosuite, pytest.mark.core]  # core: needs only the core install

HAND, LEGS = "myoHandReorient8-v0", "myoLegWalk-v0"
MUSCLES = {HAND: 39, LEGS: 80}
N = 20


def _fit(frames: np.ndarray) -> SynergyBasis:
    with warnings.catch_warnings():
        # Random-play activations are nearly Gaussian, so FastICA may stop at max_iter; the span is exact.
        warnings.simplefilter("ignore", SynergyFitWarning)
        return SynergyBasis.fit(frames, N, seed=0)


@functools.cache
def _recording(env_id: str):
    episodes = 60 if env_id == HAND else 4
    acts = record_activations(env_id, "random", episodes=episodes, seed=0, progress=False)
    return env_id, acts, _fit(acts.frames)


@pytest.fixture(params=[HAND, LEGS])
def recorded(request):
    return _recording(request.param)


def test_recorded_activations_have_the_env_muscle_count_and_lie_in_unit_range(recorded):
    env_id, acts, _ = recorded
    assert acts.probe is Probe.MUSCLE and acts.env_id == env_id
    assert acts.frames.shape[1] == MUSCLES[env_id]
    assert acts.frames.shape[0] == acts.episode_lengths.sum() > N
    assert acts.frames.min() >= 0.0 and acts.frames.max() <= 1.0
    assert acts.frames.std() > 0.01  # real activity, not a constant


def test_same_seed_records_identical_frames():
    a = record_activations(HAND, episodes=5, seed=7, progress=False)
    b = record_activations(HAND, episodes=5, seed=7, progress=False)
    c = record_activations(HAND, episodes=5, seed=8, progress=False)
    np.testing.assert_array_equal(a.frames, b.frames)
    assert a.frames.shape != c.frames.shape or not np.array_equal(a.frames, c.frames)


def test_wrapped_env_steps_with_n_and_n_plus_o_actions(recorded):
    env_id, _, basis = recorded
    for phi, dims in ((1.0, N), (0.66, N + MUSCLES[env_id])):
        env = SynergyActionWrapper(make_env(env_id), basis, phi)
        assert env.action_space.shape == (dims,)
        obs, _ = env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(5):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)) and np.isfinite(reward)
            if terminated or truncated:
                break
        inner = env.unwrapped
        low, high = inner.action_space.low, inner.action_space.high
        sent = env.action(env.action_space.sample())
        assert sent.shape == (MUSCLES[env_id],) and np.all(sent >= low) and np.all(sent <= high)
        env.close()


def _hold_error(env_id: str, basis: SynergyBasis, frames: np.ndarray, decoding: str, steps: int = 8) -> float:
    """Mean |act - decoded pattern| after holding each frame's decoded action for ``steps`` steps."""
    env = SynergyActionWrapper(make_env(env_id), basis, 1.0, decoding=decoding)
    reach_low = myosuite_sigmoid(-1.0) if env_id == HAND else 0.0
    errors = []
    for i, frame in enumerate(frames):
        z = basis.encode(frame)
        target = np.clip(basis.decode(z), reach_low, 1.0)
        env.reset(seed=i)
        for _ in range(steps):
            env.step(z)
        errors.append(np.abs(env.unwrapped.data.act - target).mean())
    env.close()
    return float(np.mean(errors))


def test_inverse_decoding_reproduces_decoded_activations_on_the_hand():
    _, acts, basis = _recording(HAND)
    frames = acts.frames[:: max(1, len(acts.frames) // 10)][:10]
    inverse = _hold_error(HAND, basis, frames, "inverse")
    direct = _hold_error(HAND, basis, frames, "direct")
    # measured (myosuite 3.0.0): inverse ~0.00015, direct (the reference's behaviour) ~0.021
    assert inverse < 0.002
    assert inverse * 10 < direct


def test_on_the_legs_the_two_decodings_coincide():
    _, acts, basis = _recording(LEGS)
    inverse = SynergyActionWrapper(make_env(LEGS), basis, 1.0, decoding="inverse")
    direct = SynergyActionWrapper(make_env(LEGS), basis, 1.0, decoding="direct")
    assert inverse.transform is not None and inverse.transform.is_identity
    z = basis.encode(acts.frames[::7])
    for row in z:
        np.testing.assert_array_equal(inverse.action(row), direct.action(row))


def test_probe_reads_the_hand_sigmoid_and_leg_identity_from_the_envs():
    hand = SynergyActionWrapper(make_env(HAND), _fit(np.random.default_rng(0).random((200, 39))), 1.0)
    assert hand.transform.sigmoid.all()
    legs = SynergyActionWrapper(make_env(LEGS), _fit(np.random.default_rng(0).random((200, 80))), 1.0)
    assert legs.transform.is_identity


def test_unstable_episodes_are_dropped_and_counted():
    env_id, episodes, seed = "myoHandReorientOOD-v0", 150, 0
    acts = record_activations(env_id, episodes=episodes, seed=seed, progress=False)
    # Oracle: MyoSuite's own instability check on the same seeded rollouts.
    env = make_env(env_id)
    env.action_space.seed(seed)
    expected = 0
    for episode in range(episodes):
        env.reset(seed=seed if episode == 0 else None)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if env.unwrapped._check_mj_instability_termination():
                expected += 1
                break
            done = terminated or truncated
    assert expected >= 1, "this seed should hit at least one unstable episode (1.4% of random episodes)"
    assert acts.info["unstable_episodes"] == expected
    assert len(acts.episode_lengths) == episodes - expected
    assert np.all(np.isfinite(acts.frames)) and acts.frames.max() <= 1.0


def test_percentile_filter_keeps_the_best_episodes():
    acts = record_activations(HAND, episodes=20, seed=0, keep_percentile=75, progress=False)
    assert len(acts.episode_returns) == 20 - acts.info["filtered_episodes"]
    assert 3 <= len(acts.episode_returns) <= 6
    assert acts.episode_returns.min() >= acts.info["return_threshold"]


def test_robot_envs_record_applied_actions():
    env = gym.make("Pendulum-v1")
    assert probe_for(env) is Probe.ACTION
    acts = record_activations(env, episodes=1, seed=0, progress=False)
    assert acts.probe is Probe.ACTION and acts.frames.shape == (200, 1)
    assert acts.frames.min() >= -2.0 and acts.frames.max() <= 2.0


def test_saved_sb3_model_as_policy(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    env = make_env(HAND)
    model = sb3.SAC("MlpPolicy", env, learning_starts=10_000, policy_kwargs={"net_arch": [16]}, seed=0)
    model.learn(60)  # no gradient step: a fixed, seeded network is enough to test loading
    path = tmp_path / "play.zip"
    model.save(path)
    from_path = record_activations(HAND, str(path), episodes=3, seed=0, progress=False)
    from_model = record_activations(HAND, model, episodes=3, seed=0, progress=False)
    np.testing.assert_array_equal(from_path.frames, from_model.frames)
    assert "SAC" in from_path.info["policy"]
