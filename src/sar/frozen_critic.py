"""Cheaper SAC updates, same numbers: the actor's loss computes no gradients for the critic's weights.

SAC's actor loss is ``E[alpha log pi(a|s) - min_i Q_i(s, a)]`` with ``a`` drawn from the actor (Haarnoja et
al. 2018, eq. 12), so its backward pass runs through the critics. stable-baselines3's ``SAC.train`` (and
sb3-contrib's TQC and CrossQ, written the same way) leaves the critics' parameters requiring gradients
there, so that backward pass also computes every critic weight's gradient, which nothing uses: the critic
optimiser zeroes them before its next step. For the paper's [400, 300] twin critics that is about a tenth of
an update's matrix products. :func:`freeze_critic_in_actor_loss` turns the critic's parameters off for the
forward pass that has the actor's actions as input (the only call whose actions require gradients), the
usual freeze of SAC implementations (OpenAI Spinning Up's ``for p in q_params: p.requires_grad = False``
around the policy loss). The actor's gradient is computed by the same operations, so training is unchanged
bit for bit (tests/test_frozen_critic.py); benchmarks/learner_cost.py --critic-grads measures the saving.

SB3 has no option for this, hence the few lines here. The patch is an attribute of the live critic, not of
its class: saved models are unchanged and load anywhere; apply it again after loading (sar.agents does).
"""

from __future__ import annotations

from typing import Any

import torch


def freeze_critic_in_actor_loss(model: Any) -> bool:
    """Patch ``model.policy.critic`` (an SB3 / sb3-contrib off-policy model's) in place so that a call whose
    actions require gradients builds no graph for the critic's weights. Returns False, changing nothing,
    for a model without such a critic. Applying it twice is harmless."""
    critic = getattr(getattr(model, "policy", None), "critic", None)
    if not isinstance(critic, torch.nn.Module) or "forward" in vars(critic):
        return False
    plain = type(critic).forward

    def forward(obs: Any, actions: torch.Tensor, *args: Any, **kwargs: Any) -> Any:
        if not (torch.is_grad_enabled() and actions.requires_grad):
            return plain(critic, obs, actions, *args, **kwargs)  # the critic's own loss, the targets
        params = [p for p in critic.parameters() if p.requires_grad]
        for p in params:
            p.requires_grad_(False)
        try:  # the graph records what required gradients when each op ran: none of these weights
            return plain(critic, obs, actions, *args, **kwargs)
        finally:
            for p in params:
                p.requires_grad_(True)

    critic.forward = forward
    return True


def unfreeze(model: Any) -> None:
    """Undo :func:`freeze_critic_in_actor_loss` (for side-by-side measurements)."""
    critic = model.policy.critic
    if "forward" in vars(critic):
        del critic.forward
