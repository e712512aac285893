"""Agent settings, save/load with the normaliser, and evaluation records (real MyoSuite where it matters)."""

from __future__ import annotations

import tempfile

import numpy as np
import pytest

from conftest import EchoEnv
from sar.agents import Agent, AgentConfig, make_vec_env
from sar.envs import make_env
from sar.evaluate import EvalResult, evaluate
from sar.tasks import TASKS, Family, Metric, get_task, task_for_env


@pytest.mark.parametrize(
    ("n_envs", "ups", "expected"), [(1, 1.0, (1, 1)), (1, 0.25, (4, 1)), (4, 0.25, (1, 1)), (2, 2.0, (1, 4))]
)
def test_update_schedule(n_envs, ups, expected):
    assert AgentConfig(n_envs=n_envs, updates_per_step=ups).schedule() == expected


def test_unschedulable_and_bad_settings_are_refused():
    with pytest.raises(ValueError, match="cannot be scheduled exactly"):
        AgentConfig(updates_per_step=0.3)
    with pytest.raises(ValueError, match="n_envs"):
        AgentConfig(n_envs=0)
    with pytest.raises(ValueError, match="algo must be one of sac, tqc, crossq, simba; got 'ddpg'"):
        AgentConfig(algo="ddpg")


def test_config_defaults_are_the_papers_and_round_trip():
    cfg = AgentConfig()
    assert (cfg.net_arch, cfg.learning_rate, cfg.learning_starts, cfg.batch_size, cfg.tau, cfg.gamma) == (
        (400, 300),
        1e-3,
        3000,
        256,
        0.02,
        0.98,
    )
    assert AgentConfig(**cfg.to_dict()) == cfg


def test_task_registry():
    assert get_task("reorient100").env_id == "myoHandReorient100-v0"
    assert get_task("myoLegWalk-v0").metric is Metric.DISTANCE
    with pytest.raises(ValueError, match="choose one of reorient8, reorient100"):
        get_task("reorient1000")
    assert task_for_env("Humanoid-v5").family is Family.ROBOT
    assert len({spec.env_id for spec in TASKS.values()}) == len(TASKS)


def test_evaluate_on_a_fake_env_scores_by_return():
    class Done(EchoEnv):
        def step(self, action):
            obs, *_ = super().step(action)
            return obs, 1.0, len(self.received) % 3 == 0, False, {}

    result = evaluate(lambda obs: np.zeros(39), Done(), episodes=2)
    assert result.metric == "return" and [e.length for e in result.episodes] == [3, 3]
    assert result.mean_return == 3.0 and result.headline() == 3.0


@pytest.mark.myosuite
def test_agent_counts_samples_and_updates_and_reloads_with_its_normaliser(tmp_path, monkeypatch):
    scratch = tmp_path / "tmp"  # where SB3's default logger would make an empty SB3-<date> folder
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    cfg = AgentConfig(
        learning_starts=100, n_envs=2, updates_per_step=0.5, buffer_size=1000, net_arch=(32, 32)
    )
    agent = Agent.create(cfg, make_vec_env([lambda: make_env("myoHandReorient8-v0")] * 2, cfg), seed=0)
    agent.model.learn(300)
    assert agent.model.num_timesteps == 300
    assert agent.model._n_updates == (300 - 100) // 2  # 0.5 updates per sample after learning starts
    assert agent.normalizer.obs_rms.count > 100  # statistics were updated while training
    assert list(scratch.glob("SB3-*")) == []  # learn() left no empty logger folder behind
    agent.save(tmp_path / "ckpt")
    loaded = Agent.load(tmp_path / "ckpt", cfg)  # no env: frozen statistics
    obs = np.random.default_rng(0).normal(size=200)
    np.testing.assert_array_equal(agent.policy()(obs), loaded.policy()(obs))
    with pytest.raises(ValueError, match=r"no model\.zip"):
        Agent.load(tmp_path / "nothing", cfg)


@pytest.mark.myosuite
def test_evaluate_reorient_records_success_both_ways_and_is_seeded(tmp_path):
    a = evaluate("random", "myoHandReorient8-v0", episodes=20, seed=3)
    b = evaluate("random", "myoHandReorient8-v0", episodes=20, seed=3)
    assert a.episodes == b.episodes
    assert a.metric == "success" and len(a.episodes) == 20
    assert all(e.solved_any or not e.solved_final for e in a.episodes)  # final success implies any-step
    assert 0.0 <= a.success_final <= a.success_any <= 0.5  # random play: a low floor, not zero
    assert EvalResult.load(a.save(tmp_path / "e.json")).episodes == a.episodes


@pytest.mark.myosuite
def test_evaluate_counts_unstable_episodes_and_keeps_them_out_of_rates():
    # seed 0's episode 130 makes the simulation unstable (3 of its first 400 random episodes do)
    result = evaluate("random", "myoHandReorientOOD-v0", episodes=140, seed=0)
    assert result.unstable_episodes >= 1
    assert len(result.stable) == 140 - result.unstable_episodes
    assert result.success_any <= result.success_any_stable  # counted as failures, or left out
    assert result.summary()["eval/unstable_episodes"] == result.unstable_episodes


@pytest.mark.myosuite
def test_walking_distance_is_measured_along_the_walking_direction():
    result = evaluate("random", "myoLegWalk-v0", episodes=2, seed=0)
    assert result.metric == "distance"
    distances = [e.distance for e in result.episodes]
    # random muscle activity makes the legs fall within ~0.4 s: the centre of mass moves well under 2 m
    assert all(np.isfinite(d) and 0.01 < abs(d) < 2.0 for d in distances)
