"""sar.frozen_critic: the actor's loss builds no gradients for the critic's weights, and training is unchanged
bit for bit, for every learner, built, loaded or continued; copies and pickles of the policy stay correct."""

from __future__ import annotations

import copy
import pickle
from dataclasses import replace
from typing import Any

import pytest
import torch

from conftest import EchoEnv
from sar.agents import Agent, AgentConfig, make_vec_env
from sar.frozen_critic import freeze_critic_in_actor_loss, is_frozen, unfreeze
from sar.learners import Algo

SMALL_NETS = {
    Algo.SAC: {"net_arch": (32, 32)},
    Algo.TQC: {"net_arch": (32, 32)},
    Algo.CROSSQ: {"net_arch": (32, 32), "critic_arch": (64, 64)},
    Algo.SIMBA: {"net_arch": (16,), "critic_arch": (32, 32)},
}


def _config(algo: Algo, precision: str = "fp32") -> AgentConfig:
    return replace(
        AgentConfig(algo=algo, learning_starts=100, batch_size=32, buffer_size=2000, precision=precision),
        **SMALL_NETS[algo],
    )


def _agent(algo: Algo, env_fn=lambda: EchoEnv(dim=3), precision: str = "fp32") -> Agent:
    cfg = _config(algo, precision)
    return Agent.create(cfg, make_vec_env([env_fn] * cfg.n_envs, cfg), seed=3)


def _q(critic: torch.nn.Module, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    q = critic(obs, actions)  # TQC: one tensor of quantiles; the others: a tuple of Q-values
    return q if isinstance(q, torch.Tensor) else torch.cat(q, dim=1)


def _trained_state(model: Any) -> dict[str, torch.Tensor]:
    """Every number training changes: the networks, each optimiser's state, the entropy coefficient."""
    state = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
    optimisers = {"actor": model.actor.optimizer, "critic": model.critic.optimizer}
    if getattr(model, "ent_coef_optimizer", None) is not None:
        optimisers["ent_coef"] = model.ent_coef_optimizer
        state["log_ent_coef"] = model.log_ent_coef
    for name, opt in optimisers.items():
        for i, entry in opt.state_dict()["state"].items():
            state |= {f"{name}.{i}.{k}": torch.as_tensor(v) for k, v in entry.items()}
    return state


def _assert_equal(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a), [k for k in a if not torch.equal(a[k], b[k])]


@pytest.mark.parametrize("algo", list(Algo))
def test_the_actor_loss_reaches_the_actions_but_not_the_critic_weights(algo):
    agent = _agent(algo)
    critic = agent.model.policy.critic
    assert is_frozen(critic)  # Agent.create applied it
    assert not freeze_critic_in_actor_loss(agent.model)  # twice: nothing more
    obs, chosen = torch.randn(8, 3), torch.rand(8, 3)
    critic.set_training_mode(False)
    seen = None
    for frozen in (True, False):
        if not frozen:
            unfreeze(agent.model)
            assert not is_frozen(critic)
        critic.zero_grad(set_to_none=True)
        actions = chosen.clone().requires_grad_(True)
        _q(critic, obs, actions).sum().backward()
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
    _q(critic, obs, torch.rand(8, 3)).sum().backward()
    assert all(p.grad is not None for p in critic.parameters())


def test_parameters_frozen_by_others_stay_frozen_and_an_error_restores_the_rest():
    critic = _agent(Algo.SAC).model.policy.critic
    first = next(critic.parameters())
    first.requires_grad_(False)
    _q(critic, torch.randn(4, 3), torch.rand(4, 3, requires_grad=True)).sum().backward()
    assert not first.requires_grad and all(p.requires_grad for p in list(critic.parameters())[1:])
    first.requires_grad_(True)
    with pytest.raises(RuntimeError):  # a wrong observation width fails inside the forward pass
        critic(torch.randn(4, 5), torch.rand(4, 3, requires_grad=True))
    assert all(p.requires_grad for p in critic.parameters())


def test_a_copied_or_pickled_policy_has_its_own_working_freeze():
    policy = _agent(Algo.SAC).model.policy
    for twin in (copy.deepcopy(policy), pickle.loads(pickle.dumps(policy))):
        assert is_frozen(twin.critic)
        with torch.no_grad():
            for p in twin.critic.parameters():
                p.add_(1.0)  # the copy's own weights give other Q-values
        obs, actions = torch.randn(4, 3), torch.rand(4, 3, requires_grad=True)
        assert not torch.equal(_q(twin.critic, obs, actions), _q(policy.critic, obs, actions))
        twin.critic.zero_grad(set_to_none=True)
        _q(twin.critic, obs, torch.rand(4, 3)).sum().backward()  # its own loss reaches its own weights
        assert all(p.grad is not None for p in twin.critic.parameters())


@pytest.mark.parametrize("algo", list(Algo))
def test_training_is_unchanged_bit_for_bit(algo, tmp_path):
    runs, start = [], None
    for frozen in (True, False):
        agent = _agent(algo)
        if not frozen:
            unfreeze(agent.model)
        assert is_frozen(agent.model.policy.critic) == frozen
        start = start or {k: v.clone() for k, v in agent.model.policy.state_dict().items()}
        agent.model.learn(250)  # 150 updates after 100 random samples
        runs.append(_trained_state(agent.model))
    _assert_equal(*runs)
    assert not all(torch.equal(runs[0][f"policy.{k}"], v) for k, v in start.items())  # it trained
    # saved, then loaded or continued (RL+Curr), it is applied again; the file holds no trace of it
    agent.save(tmp_path / "a", replay_buffer=False)
    assert is_frozen(Agent.load(tmp_path / "a", agent.config, None).model.policy.critic)
    venv = make_vec_env([lambda: EchoEnv(dim=3)], agent.config)
    assert is_frozen(Agent.continue_from(tmp_path / "a", agent.config, venv, seed=1).model.policy.critic)


@pytest.mark.myosuite
@pytest.mark.slow
@pytest.mark.parametrize("precision", ["fp32", "bf16"])
def test_sac_training_is_unchanged_bit_for_bit_on_a_real_env(precision):
    from sar.envs import make_env

    runs = []
    for frozen in (True, False):
        agent = _agent(Algo.SAC, lambda: make_env("myoHandReorient8-v0"), precision)
        if not frozen:
            unfreeze(agent.model)
        assert is_frozen(agent.model.policy.critic) == frozen
        agent.model.learn(250)
        runs.append(_trained_state(agent.model))
    _assert_equal(*runs)
