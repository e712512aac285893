"""The paper's experiments beyond physiology (Sec. "Extending SAR beyond physiological control").

- ``shadowhand-transfer``: play on the Shadow Hand's egg (HandManipulateEggRotate-v1, end-to-end SAC), SAR
  from its rollouts (coordinated joint targets, N = 10 of 20 actions: the paper's halving of the action
  dimension), SAR-RL (phi 0.66, the hand's) on the capsule (sarShadowCapsuleRotate-v0) against RL-E2E and
  RL+Curr, zero-shot on the cylinder, and SAR-RL against RL-E2E trained on the cylinder
  (sarShadowCylinderRotate-v0) with the same budget. Success: gymnasium-robotics' ``is_success``.
- ``shadowhand-reorient``: the Reorient100 experiment on the Shadow Hand: play on sarShadowReorient8-v0
  (MyoSuite's 2 x 4 objects scaled to the Shadow Hand, one per episode), SAR (N = 10) from it, SAR-RL
  (phi 0.66) on sarShadowReorient100-v0 (its 25 x 4) against RL-E2E and RL+Curr.
- ``humanoid``: a short end-to-end play run on gymnasium's Humanoid-v5 (the paper's Humanoid-v2 is gone
  from gymnasium 1.x; v5 has the same body, 17 torque actions in [-0.4, 0.4], and a 348-dim observation
  with contact forces), SAR from it (N = 8 of 17), SAR-RL (phi 0.66) on the same env against RL-E2E at
  equal total samples; scored by return (the paper's table: SAR 6104 at 1.25M samples).

Both Shadow Hand recipes train on the dense-reward twins of these ids (:func:`sar.robots.dense`: minus the
rotation distance each step): on the library's sparse -1 per step, SAC learned nothing in the quick budget
(docs/results.md). Success is scored the same on either.

The paper gives neither recipe's budgets, N or phi for these systems: the values here are our choices,
said so in docs/experiments.md, with the paper's 1.25M total for the humanoid.
"""

from __future__ import annotations

from sar.agents import AgentConfig
from sar.experiments.recipe import QUICK_AGENT, Budget, Recipe, smoke_budget
from sar.robots import HUMANOID, SHADOW_PLAY, SHADOW_REORIENT, SHADOW_VARIANTS, dense
from sar.runconfig import Method

_MEASURED = (
    "measured by benchmarks/robot_throughput.py (docs/robots/throughput.json; 2-core AMD EPYC VM, one run "
    "per core, first 20k samples): the quick agent trains the Shadow Hand egg at 163, its Reorient100 at "
    "138 and Humanoid-v5 at 131 samples/s, 1.06 / 0.90 / 0.85x myoHandReorient100-v0 measured beside "
    "them; longer runs slow as the replay buffer fills (the MyoHand: 115 samples/s over a whole quick run)"
)


def _shadow_presets(*, transfer: int, paper_train: int, paper_why: str) -> dict[str, Budget]:
    """The two Shadow Hand recipes' presets: the same quick sizes, the paper's where it gives any."""
    return {
        "smoke": smoke_budget(transfer=600 if transfer else 0, activation_episodes=4, eval_episodes=3),
        "quick": Budget(
            play=300_000,
            train=300_000,
            transfer=300_000 if transfer else 0,
            agent=QUICK_AGENT,
            curve_every=50_000,
            curve_episodes=50,
            activation_episodes=1000,
            eval_episodes=500,
            why=f"RL-E2E's 600k samples in about 1.3-1.5 h of one core, like the MyoHand's; {_MEASURED}",
        ),
        "paper": Budget(
            play=1_000_000,
            train=paper_train,
            transfer=transfer,
            agent=AgentConfig(),
            activation_episodes=1000,
            eval_episodes=1000,
            checkpoint_every=50_000,
            curve_every=50_000,
            why=paper_why,
        ),
    }


SHADOWHAND_TRANSFER = Recipe(
    name="shadowhand-transfer",
    description="Shadow Hand: play on the egg, SAR-RL on the capsule, zero-shot and trained on the cylinder",
    play_env=dense(SHADOW_PLAY),
    train_env=dense(SHADOW_VARIANTS["capsule"]),
    n_synergies=10,
    phi=0.66,
    zero_shot=(dense(SHADOW_VARIANTS["cylinder"]),),
    transfer_envs=(dense(SHADOW_VARIANTS["cylinder"]),),
    transfer_methods=(Method.SAR, Method.E2E),
    presets=_shadow_presets(
        transfer=1_000_000,
        paper_train=1_000_000,
        paper_why="the paper does not give the Shadow Hand's budgets: 1M per phase is our choice",
    ),
)

SHADOWHAND_REORIENT = Recipe(
    name="shadowhand-reorient",
    description="Shadow Hand: play on 8 objects (2 x 4 shapes), SAR-RL on 100 (25 x 4), against RL-E2E",
    play_env=dense(SHADOW_REORIENT["8"]),
    train_env=dense(SHADOW_REORIENT["100"]),
    n_synergies=10,
    phi=0.66,
    zero_shot=(),
    presets=_shadow_presets(
        transfer=0,
        paper_train=2_000_000,
        paper_why="the MyoHand Reorient100 budgets (play 1M, train 2M); the paper gives none here",
    ),
)

HUMANOID_RECIPE = Recipe(
    name="humanoid",
    description="Humanoid-v5: a short play run, SAR from it, SAR-RL on the same env against RL-E2E",
    play_env=HUMANOID,
    train_env=HUMANOID,
    n_synergies=8,
    phi=0.66,
    zero_shot=(),
    presets={
        # 8 falls of ~20 steps: ~160 frames, the fit needs 10 x N = 80 distinct
        "smoke": smoke_budget(activation_episodes=8, eval_episodes=2),
        "quick": Budget(
            play=100_000,
            train=500_000,
            agent=QUICK_AGENT,
            curve_every=50_000,
            curve_episodes=10,  # episodes of up to 1000 steps
            activation_episodes=100,
            eval_episodes=50,
            why=f"RL-E2E's 600k samples in about 1.3-1.5 h of one core, like the MyoHand's; {_MEASURED}",
        ),
        "paper": Budget(
            play=250_000,
            train=1_000_000,
            agent=AgentConfig(),
            activation_episodes=200,
            eval_episodes=100,
            checkpoint_every=50_000,
            curve_every=50_000,
            curve_episodes=10,
            why="the paper's 1.25M total samples (its table); the play run's 250k is our choice",
        ),
    },
)
