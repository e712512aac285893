"""Activation recording that captures behaviour: distinct episodes and frames, the fit's refusal and warning,
and stochastic (seeded) recording of a real SB3 policy on the legs, whose resets are all the same."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sar.activations import ActivationSet, Probe, distinct_episodes, distinct_frames, record_activations

LEGS = "myoLegWalk-v0"


def _repeated(episodes: int, length: int, muscles: int = 80, seed: int = 0) -> ActivationSet:
    """``episodes`` copies of one random episode of ``length`` frames: a deterministic replay."""
    one = np.random.default_rng(seed).uniform(size=(length, muscles)).astype(np.float32)
    frames = np.concatenate([one] * episodes)
    return ActivationSet(frames, np.zeros(episodes), np.full(episodes, length), LEGS, Probe.MUSCLE)


def _varied(episodes: int, length: int, muscles: int = 80, seed: int = 0) -> ActivationSet:
    frames = np.random.default_rng(seed).uniform(size=(episodes * length, muscles)).astype(np.float32)
    return ActivationSet(frames, np.zeros(episodes), np.full(episodes, length), LEGS, Probe.MUSCLE)


# ----------------------------------------------------------------------------- counting


@pytest.mark.core
def test_identical_episodes_count_once():
    acts = _repeated(100, 86)
    assert acts.frames.shape == (8600, 80)
    assert acts.distinct_episodes == 1 and acts.distinct_frames == 86
    varied = _varied(5, 40)
    assert varied.distinct_episodes == 5 and varied.distinct_frames == 200


@pytest.mark.core
def test_frames_are_compared_at_a_tolerance_of_1e6():
    base = np.random.default_rng(1).uniform(0.1, 0.9, size=(50, 4))
    assert distinct_frames(np.concatenate([base, base + 1e-9])) == 50  # below the tolerance: the same
    assert distinct_frames(np.concatenate([base, base + 1e-4])) == 100
    assert distinct_frames(np.array([[0.0, 1.0], [-0.0, 1.0]])) == 1
    # episodes are compared bit for bit: a different length or one changed value makes another episode
    frames = np.concatenate([base[:10], base[:10], base[:9], base[:10] + 1e-7]).astype(np.float32)
    assert distinct_episodes(frames, np.array([10, 10, 9, 10])) == 3


@pytest.mark.core
def test_the_counts_and_the_mode_are_in_the_file_header(tmp_path):
    acts = _repeated(4, 30)
    loaded = ActivationSet.load(acts.save(tmp_path / "a.npz"))
    assert loaded.info["distinct_episodes"] == 1 and loaded.info["distinct_frames"] == 30
    assert loaded.info["distinct_tolerance"] == pytest.approx(1e-6)
    assert loaded.recording == "unknown"  # made by hand
    old = ActivationSet(acts.frames, acts.episode_returns, acts.episode_lengths, LEGS, Probe.MUSCLE,
                        info={"deterministic": True})  # fmt: skip
    assert old.recording == "deterministic"  # a file from before the mode was recorded


# ----------------------------------------------------------------------------- the fit's rule


@pytest.mark.core
def test_a_fit_on_repeated_episodes_is_refused_with_the_problem_and_the_fix():
    acts = _repeated(100, 86)
    with pytest.raises(ValueError) as caught:
        acts.check_fit(20)
    message = str(caught.value)
    assert "only 86 distinct frames among 8,600 for N=20 synergies (need >= 200)" in message
    assert "99 of 100 recorded episodes repeat another one exactly" in message
    assert "record stochastically (the default) or from randomised resets" in message
    assert acts.check_fit(8) != []  # 86 >= 80 distinct: allowed, with the warning
    assert acts.check_fit(81) == []  # more synergies than muscles: the fit itself says so


@pytest.mark.core
def test_fewer_than_half_distinct_frames_warns_and_enough_passes():
    half = ActivationSet(
        np.concatenate([_varied(3, 100).frames] * 3), np.zeros(9), np.full(9, 100), LEGS, Probe.MUSCLE
    )
    assert half.distinct_frames == 300 and half.frames.shape[0] == 900
    (message,) = half.check_fit(20)
    assert "only 300 of 900 frames are distinct (33%)" in message
    assert "6 of 9 recorded episodes repeat another one exactly" in message
    assert _varied(5, 40).check_fit(20) == []  # 200 distinct of 200: exactly enough


def _sar(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sar.cli", *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.core
def test_sar_fit_refuses_repeats_and_warns_on_half(tmp_path):
    refused = _sar("fit", str(_repeated(100, 86).save(tmp_path / "r.npz")), "--n", "20", "-o",
                   str(tmp_path / "r-syn.npz"))  # fmt: skip
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "only 86 distinct frames among 8,600 for N=20 synergies (need >= 200)" in refused.stderr
    assert not (tmp_path / "r-syn.npz").exists()

    half = ActivationSet(
        np.concatenate([_varied(3, 100, muscles=12).frames] * 3), np.zeros(9), np.full(9, 100), LEGS,
        Probe.MUSCLE,
    )  # fmt: skip
    done = _sar("fit", str(half.save(tmp_path / "h.npz")), "--n", "4", "-o", str(tmp_path / "h-syn.npz"))
    assert done.returncode == 0, done.stderr
    assert "warning: only 300 of 900 frames are distinct" in done.stderr
    assert "900 frames (300 distinct) x 12 muscles from 9 episodes (3 distinct, unknown)" in done.stdout
    from sar.synergies import SynergyBasis

    source = SynergyBasis.load(tmp_path / "h-syn.npz").info["source"]
    assert source["distinct_frames"] == 300 and source["distinct_episodes"] == 3


# ----------------------------------------------------------------------------- on the legs


def _untrained_sac():
    """A real SB3 SAC model, untrained, with sar's observation normaliser: a play policy's shape."""
    from sar.agents import Agent, AgentConfig, make_vec_env
    from sar.envs import make_env

    config = AgentConfig(net_arch=(32,), batch_size=64, buffer_size=64, device="cpu")
    return Agent.create(config, make_vec_env([lambda: make_env(LEGS)], config), seed=0)


@pytest.fixture(scope="module")
def legs_agent():
    return _untrained_sac()


def _record(agent, deterministic: bool, seed: int = 0, episodes: int = 3) -> ActivationSet:
    return record_activations(LEGS, agent.policy(deterministic), episodes, seed,
                              deterministic=deterministic, progress=False)  # fmt: skip


@pytest.mark.myosuite
def test_deterministic_recording_on_the_legs_repeats_one_episode(legs_agent):
    acts = _record(legs_agent, deterministic=True)
    # myoLegWalk-v0 resets to one pose (reset_type 'init'): the mean action replays one episode
    assert len(acts.episode_lengths) == 3 and acts.distinct_episodes == 1
    assert acts.distinct_frames == acts.episode_lengths[0]
    assert acts.info["recording"] == "deterministic" and acts.info["distinct_episodes"] == 1


@pytest.mark.myosuite
def test_stochastic_recording_on_the_legs_differs_and_is_reproducible(legs_agent):
    import torch

    torch.manual_seed(123)
    before = torch.get_rng_state()
    acts = _record(legs_agent, deterministic=False)
    assert torch.equal(torch.get_rng_state(), before)  # the caller's torch RNG is left as it was
    assert acts.distinct_episodes == 3 and acts.distinct_frames == acts.frames.shape[0]
    assert acts.info["recording"] == "stochastic" and acts.info["distinct_frames"] == acts.distinct_frames
    again = _record(legs_agent, deterministic=False)
    np.testing.assert_array_equal(acts.frames, again.frames)
    other = _record(legs_agent, deterministic=False, seed=1)
    assert other.frames.shape != acts.frames.shape or not np.array_equal(other.frames, acts.frames)


@pytest.mark.myosuite
def test_a_model_is_recorded_stochastically_by_default(legs_agent):
    acts = record_activations(LEGS, legs_agent.model, episodes=2, seed=0, progress=False)
    assert acts.info["recording"] == "stochastic" and "stochastic" in acts.info["policy"]
    assert acts.distinct_episodes == 2


@pytest.mark.myosuite
def test_the_play_pipeline_records_stochastically_and_refuses_a_deterministic_replay(tmp_path):
    from sar.agents import AgentConfig
    from sar.experiments.phases import SynergyPhase
    from sar.train import TrainConfig, train

    # no gradient step (learning_starts > steps): a finished play run in seconds
    agent = AgentConfig(net_arch=(32,), learning_starts=1000, batch_size=64, buffer_size=1000, device="cpu")
    play = train(TrainConfig(LEGS, 200, agent=agent, checkpoint_every=1000), tmp_path / "play")
    # an untrained policy falls after ~40 steps: 4 episodes give ~160 frames, one episode fewer than 80
    stochastic = SynergyPhase(play, tmp_path / "syn", LEGS, n_synergies=8, episodes=4, keep_percentile=None,
                              seed=0)  # fmt: skip
    assert "4 stochastic play episodes" in stochastic.describe()
    stochastic.run()
    fit = json.loads((tmp_path / "syn" / "fit.json").read_text())
    assert fit["recording"] == "stochastic" and fit["distinct_frames"] == fit["frames"] >= 80
    assert fit["distinct_episodes"] == fit["episodes_kept"] == 4
    header = ActivationSet.load(tmp_path / "syn" / "activations.npz").info
    assert header["recording"] == "stochastic" and header["distinct_frames"] == fit["distinct_frames"]

    replay = SynergyPhase(play, tmp_path / "det", LEGS, n_synergies=8, episodes=4, keep_percentile=None,
                          seed=0, deterministic=True)  # fmt: skip
    with pytest.raises(ValueError, match="3 of 4 recorded episodes repeat another one exactly"):
        replay.run()
    assert not replay.done()
    header = ActivationSet.load(tmp_path / "det" / "activations.npz").info
    assert header["recording"] == "deterministic" and header["distinct_episodes"] == 1
