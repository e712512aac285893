"""sar.frozen_critic: the actor's loss builds no gradients for the critic's weights, and training is unchanged
bit for bit, for every learner, built or loaded."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from conftest import EchoEnv
from sar.agents import Agent, AgentConfig, make_vec_env
from sar.frozen_critic import freeze_critic_in_actor_loss, unfreeze
from sar.learners import Algo

SMALL_NETS = {
    Algo.SAC: {"net_arch": (32, 32)},
    Algo.TQC: {"net_arch": (32, 32)},
    Algo.CROSSQ: {"net_arch": (32, 32), "critic_arch": (64, 64)},
    Algo.SIMBA: {"net_arch": (16,), "critic_arch": (32, 32)},
}


def _agent(algo: Algo, env_fn, precision: str = "fp32", **extra) -> Agent:
    cfg = replace(
        AgentConfig(algo=algo, learning_starts=100, batch_size=32, buffer_size=2000, precision=precision),
        **SMALL_NETS[algo],
        **extra,
    )
    return Agent.create(cfg, make_vec_env([env_fn] * cfg.n_envs, cfg), seed=3)


@pytest.mark.parametrize("algo", list(Algo))
def test_the_actor_loss_reaches_the_actions_but_not_the_critic_weights(algo):
    agent = _agent(algo, lambda: EchoEnv(dim=3))
    critic = agent.model.policy.critic
    assert "forward" in vars(critic)  # Agent.create applied it
    assert not freeze_critic_in_actor_loss(agent.model)  # twice: nothing more
    obs, chosen = torch.randn(8, 3), torch.rand(8, 3)
    critic.set_training_mode(False)
    for frozen in (True, False):
        if not frozen:
            unfreeze(agent.model)
        critic.zero_grad(set_to_none=True)
        actions = chosen.clone().requires_grad_(True)
        q = critic(obs, actions)  # TQC: one tensor of quantiles; the others: a tuple of Q-values
        (q if isinstance(q, torch.Tensor) else torch.cat(q, dim=1)).sum().backward()
        got = [p.grad for p in critic.parameters()]
        assert all(g is None for g in got) if frozen else all(g is not None for g in got)
        assert actions.grad is not None and actions.grad.abs().sum() > 0
        assert all(p.requires_grad for p in critic.parameters())  # restored after the call
        if frozen:
            seen = actions.grad.clone()
        else:
            assert torch.equal(actions.grad, seen)
    # the critic's own loss (actions from the buffer) still trains its weights
    freeze_critic_in_actor_loss(agent.model)
    critic.zero_grad(set_to_none=True)
    q = critic(obs, torch.rand(8, 3))
    (q if isinstance(q, torch.Tensor) else torch.cat(q, dim=1)).sum().backward()
    assert all(p.grad is not None for p in critic.parameters())


@pytest.mark.myosuite
@pytest.mark.slow
@pytest.mark.parametrize(
    "algo,precision",
    [(Algo.SAC, "fp32"), (Algo.SAC, "bf16"), (Algo.TQC, "fp32"), (Algo.CROSSQ, "fp32"), (Algo.SIMBA, "fp32")],
)
def test_training_is_unchanged_bit_for_bit_on_a_real_env(algo, precision, tmp_path):
    from sar.envs import make_env

    runs, start = [], None
    for frozen in (True, False):
        agent = _agent(algo, lambda: make_env("myoHandReorient8-v0"), precision)
        if not frozen:
            unfreeze(agent.model)
        start = start or {k: v.clone() for k, v in agent.model.policy.state_dict().items()}
        agent.model.learn(400)  # 300 updates after 100 random samples
        runs.append(agent)
    (frozen_agent, plain_agent) = runs
    a, b = frozen_agent.model.policy.state_dict(), plain_agent.model.policy.state_dict()
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a), [k for k in a if not torch.equal(a[k], b[k])]
    assert not all(torch.equal(a[k], start[k]) for k in a)  # it trained: the weights moved
    if hasattr(frozen_agent.model, "log_ent_coef"):
        assert torch.equal(frozen_agent.model.log_ent_coef, plain_agent.model.log_ent_coef)
    # saved and loaded, the patch is applied again; the file holds no trace of it
    frozen_agent.save(tmp_path / "a", replay_buffer=False)
    loaded = Agent.load(tmp_path / "a", frozen_agent.config, None)
    assert "forward" in vars(loaded.model.policy.critic)
