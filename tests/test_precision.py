"""bfloat16 matrix products: close to float32, gradients flow, parameters and saved models unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from conftest import EchoEnv
from sar.agents import Agent, AgentConfig, make_vec_env
from sar.precision import BF16Linear, hidden_linears, use_bf16_matmuls


def test_bf16_linear_is_close_to_fp32_and_returns_fp32():
    torch.manual_seed(0)
    layer = nn.Linear(200, 400)
    x = torch.randn(256, 200)
    exact = layer(x)
    layer.__class__ = BF16Linear
    approx = layer(x)
    assert isinstance(layer, BF16Linear) and approx.dtype == torch.float32
    rel = (approx - exact).norm() / exact.norm()
    assert 1e-5 < rel < 1e-2  # rounded (so bf16 really ran), but only to bf16's ~3 significant digits


def test_gradients_reach_float32_parameters():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(8, 16), nn.ReLU(), nn.Linear(16, 16), nn.ReLU(), nn.Linear(16, 1))
    reference = nn.Sequential(nn.Linear(8, 16), nn.ReLU(), nn.Linear(16, 16), nn.ReLU(), nn.Linear(16, 1))
    reference.load_state_dict(net.state_dict())
    assert use_bf16_matmuls(net) == 2 and type(net[4]) is nn.Linear  # the output layer stays float32
    x = torch.randn(64, 8)
    net(x).pow(2).mean().backward()
    reference(x).pow(2).mean().backward()
    for p, q in zip(net.parameters(), reference.parameters(), strict=True):
        assert p.dtype == torch.float32 and p.grad.dtype == torch.float32
        assert torch.allclose(p.grad, q.grad, rtol=0.05, atol=1e-3)


def test_agent_in_bf16_trains_saves_and_loads_in_bf16(tmp_path):
    cfg = AgentConfig(
        learning_starts=50, net_arch=(32, 32), batch_size=32, buffer_size=1000, precision="bf16"
    )
    agent = Agent.create(cfg, make_vec_env([lambda: EchoEnv(dim=3)], cfg), seed=0)
    policy = agent.model.policy
    bf16 = {id(m) for m in policy.modules() if isinstance(m, BF16Linear)}
    # hidden layers: 2 in the actor, 2 per critic (2 critics, 2 target critics); outputs stay float32
    assert len(bf16) == 2 + 4 * 2 and bf16 == {id(m) for m in hidden_linears(policy)}
    outputs = [policy.actor.mu, policy.actor.log_std, *(q[-1] for q in policy.critic.q_networks)]
    assert all(type(m) is nn.Linear for m in outputs)
    agent.model.learn(120)
    before = {k: v.clone() for k, v in agent.model.policy.state_dict().items()}
    agent.save(tmp_path / "a")
    loaded = Agent.load(tmp_path / "a", cfg)
    assert sum(isinstance(m, BF16Linear) for m in loaded.model.policy.modules()) == len(bf16)
    after = loaded.model.policy.state_dict()
    assert before.keys() == after.keys() and all(torch.equal(before[k], after[k]) for k in before)
    action = loaded.policy()(np.zeros(EchoEnv(dim=3).observation_space.shape))
    assert np.all(np.isfinite(action))


def test_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="precision must be one of fp32, bf16, auto; got 'fp8'"):
        AgentConfig(precision="fp8")


def test_auto_precision_is_bf16_only_where_the_cpu_multiplies_bfloat16(monkeypatch):
    from sar import agents
    from sar.agents import AgentConfig, Precision, resolve_precision

    assert resolve_precision("fp32") is Precision.FP32 and resolve_precision("bf16") is Precision.BF16
    monkeypatch.setattr(agents, "_cpu_bf16_flags", lambda: ["amx_bf16"])
    assert resolve_precision("auto") is Precision.BF16
    assert agents.decide_precision("auto") == (Precision.BF16, "auto: cpu has amx_bf16")
    monkeypatch.setattr(agents, "_cpu_bf16_flags", lambda: [])
    assert resolve_precision(Precision.AUTO) is Precision.FP32
    assert "emulated" in agents.check_precision_runs_here("bf16")
    assert agents.check_precision_runs_here("fp32") is None
    assert AgentConfig(**AgentConfig(precision="auto").to_dict()).precision is Precision.AUTO
