"""MyoLegs locomotion (paper, Sec. "SAR enables robust locomotion" and appendix tables).

Play on myoLegWalk-v0, SAR (N = 20, phi = 1: synergies only), SAR-RL on myoLegWalk-v0, zero-shot on rough
terrain, and few-shot transfer with the same SAR on the hilly, stair and rough terrains and the diagonal walk
(the paper's four transfer conditions; :mod:`sar.legs`).
"""

from __future__ import annotations

from sar.agents import AgentConfig
from sar.experiments.recipe import QUICK_AGENT, Budget, Recipe, fast_budget, smoke_budget

_QUICK = Budget(
    play=250_000,
    train=250_000,
    transfer=250_000,
    agent=QUICK_AGENT,
    curve_every=25_000,
    curve_episodes=10,  # episodes of up to 1000 steps: 10 cost ~10k env steps per evaluation
    activation_episodes=100,
    eval_episodes=50,
    why=(
        "the hand's quick settings (4 envs, 0.25 updates per sample) at the paper's 1:1 play:train "
        "ratio; the legs' update is ~1.5x the hand's (3 vs 2 GFLOP), so RL-E2E's 500k samples take "
        "about 2 h per run on one core"
    ),
)

LOCOMOTION = Recipe(
    name="locomotion",
    description="MyoLegs: play and SAR-RL on flat walking, zero-shot on rough terrain, transfer to terrains",
    play_env="myoLegWalk-v0",
    train_env="myoLegWalk-v0",
    n_synergies=20,
    phi=1.0,
    zero_shot=("myoLegRoughTerrainWalk-v0",),
    transfer_envs=(
        "myoLegHillyTerrainWalk-v0",
        "myoLegStairTerrainWalk-v0",
        "myoLegRoughTerrainWalk-v0",
        "sarLegWalkDiagonal-v0",  # the paper's "directionality change environment" (sar.legs)
    ),
    presets={
        # 10 falls of ~41 steps: ~400 frames, the fit needs 10 x N = 200 distinct
        "smoke": smoke_budget(transfer=600, activation_episodes=10, eval_episodes=1),
        "quick": _QUICK,
        "fast": fast_budget(
            _QUICK,
            why=(
                "quick's samples and evaluations with the agent picked on the hand (Reorient8, "
                "docs/performance.md): no learner was raced on the legs, where every policy falls within "
                "75-171 steps at these budgets (campaign item 1); measured there is only its cost, "
                "0.85x SAC's samples per second (learner_cost.py --env myoLegWalk-v0), not whether it "
                "walks sooner"
            ),
        ),
        "medium": Budget(
            play=1_500_000,
            train=1_500_000,
            transfer=500_000,
            agent=AgentConfig(n_envs=16, updates_per_step=0.25, precision="auto"),
            checkpoint_every=50_000,
            curve_every=100_000,
            curve_episodes=10,
            activation_episodes=200,
            eval_episodes=50,
            why=(
                "none of play, SAR-RL or RL-E2E walked at quick (evidence campaign item 1: -0.97 to -1.97 m "
                "on flat ground); MyoSuite users report RL-E2E reaching ~1e4 return at 3M samples with 16 "
                "envs at 0.25 updates per sample, so the paper's play and train samples (1.5M each, RL-E2E "
                "3M) with that agent: ~7.5M samples, ~17 core-hours at ~120 samples/s per core"
            ),
        ),
        "paper": Budget(
            play=1_500_000,
            train=1_500_000,
            transfer=2_500_000,
            agent=AgentConfig(),
            activation_episodes=1000,
            eval_episodes=100,
            checkpoint_every=50_000,
            curve_every=50_000,
            curve_episodes=10,
            why="the paper's budgets (play 1.5M, train 1.5M, transfer 2.5M per terrain)",
        ),
    },
)
