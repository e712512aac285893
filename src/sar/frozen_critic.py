"""Cheaper SAC updates, same numbers: the actor's loss computes no gradients for the critic's weights.

SAC's actor loss is ``E[alpha log pi(a|s) - min_i Q_i(s, a)]`` with ``a`` drawn from the actor (Haarnoja
et al. 2018, eq. 12), so its backward pass runs through the critics. stable-baselines3's ``SAC.train`` (and
sb3-contrib's TQC and CrossQ, written the same way) leaves the critics' parameters requiring gradients
there, so that backward pass also computes every critic weight's gradient, which nothing uses: the critic
optimiser zeroes them before its next step. For the paper's [400, 300] twin critics that is about a tenth
of an update's matrix products (measured: 0.88x its floating-point operations, 0.91x its time; see
docs/performance.md).
:func:`freeze_critic_in_actor_loss` switches the critic's parameters off for the forward pass that has the
actor's actions as input (the only call whose actions require gradients), the usual freeze of SAC
implementations (OpenAI Spinning Up's ``for p in q_params: p.requires_grad = False`` around the policy
loss). The actor's gradient comes from the same operations, so training is unchanged bit for bit
(tests/test_frozen_critic.py); ``benchmarks/learner_cost.py --critic-grads`` measures the saving.

SB3 has no option for this, hence the few lines here: a forward pre-hook on the critic that switches its
parameters off, and a forward hook (always called, so an exception restores them too) that switches them
back on. The hooks are module-level functions that act on the module they are called with, so a deep copy
of the policy keeps correct hooks of its own and the policy still pickles. Saved models (SB3 saves the
parameters) are unchanged and load anywhere; apply it again after loading (sar.agents does).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

_FROZEN = "_sar_frozen_for_actor_loss"
"""The critic's attribute, set only during a frozen call: the parameters to switch back on."""


def _actions(args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
    if len(args) > 1:
        return args[1]
    return kwargs.get("actions", kwargs.get("action"))  # SB3 / sb3-contrib name it either way


def _freeze(module: nn.Module, args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
    actions = _actions(args, kwargs)
    if _FROZEN in vars(module) or not torch.is_grad_enabled():
        return
    if isinstance(actions, torch.Tensor) and actions.requires_grad:  # the actor's loss; not the critic's own
        params = [p for p in module.parameters() if p.requires_grad]  # ones frozen by others stay so
        for p in params:
            p.requires_grad_(False)  # the graph records what required gradients when each op ran
        vars(module)[_FROZEN] = params


def _restore(module: nn.Module, args: tuple[Any, ...], kwargs: dict[str, Any], output: Any) -> None:
    for p in vars(module).pop(_FROZEN, ()):
        p.requires_grad_(True)


def is_frozen(critic: nn.Module) -> bool:
    """Whether :func:`freeze_critic_in_actor_loss` has been applied to ``critic``."""
    return _freeze in critic._forward_pre_hooks.values()


def freeze_critic_in_actor_loss(model: Any) -> bool:
    """Hook ``model.policy.critic`` (an SB3 / sb3-contrib off-policy model's) so that a call whose actions
    require gradients builds no graph for the critic's weights. Returns False, changing nothing, for a
    model without such a critic or one already hooked."""
    critic = getattr(getattr(model, "policy", None), "critic", None)
    if not isinstance(critic, nn.Module) or is_frozen(critic):
        return False
    critic.register_forward_pre_hook(_freeze, with_kwargs=True)
    critic.register_forward_hook(_restore, with_kwargs=True, always_call=True)
    return True


def unfreeze(model: Any) -> None:
    """Undo :func:`freeze_critic_in_actor_loss` (for side-by-side measurements)."""
    critic = model.policy.critic
    for hooks, fn in ((critic._forward_pre_hooks, _freeze), (critic._forward_hooks, _restore)):
        for key in [k for k, f in hooks.items() if f is fn]:
            del hooks[key]
            for extra in (critic._forward_pre_hooks_with_kwargs, critic._forward_hooks_with_kwargs,
                          critic._forward_hooks_always_called):  # fmt: skip
                extra.pop(key, None)
