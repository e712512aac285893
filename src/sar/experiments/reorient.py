"""MyoHand reorientation (paper, Sec. "SAR enables generalizable dexterous manipulation" and appendix tables).

Play on myoHandReorient8-v0, SAR from the play policy's activations (N = 20, VAF > 0.8), SAR-RL with
phi = 0.66 on myoHandReorient100-v0, zero-shot tests on myoHandReorientID-v0, myoHandReorientOOD-v0 and the
real objects (sarHandReorientRealObjs-v0, :mod:`sar.realobjs`), and few-shot transfer to the real objects
with the first 8 synergies only against RL-E2E (Sec. "SAR transfer learning on Real World Objects"; RL-E2E
gets play + transfer samples, the paper's equal-total-samples rule).
"""

from __future__ import annotations

from sar.agents import AgentConfig
from sar.experiments.recipe import QUICK_AGENT, Budget, Recipe, fast_budget, smoke_budget
from sar.realobjs import SET_ENV_ID
from sar.runconfig import Method

_QUICK = Budget(
    play=250_000,
    train=300_000,
    transfer=100_000,
    agent=QUICK_AGENT,
    curve_every=25_000,
    activation_episodes=1000,
    eval_episodes=500,
    why=(
        "measured on this 2-core machine (SB3 torch, one run per core, 1 thread): 1 env at 1 update "
        "per sample gives 29 samples/s, 4 envs at 0.25 updates per sample 115 samples/s, and "
        "REFERENCE.md found both learn about equally per wall-clock on this task, so 4 x 0.25 buys "
        "4x the samples. Sized so that the whole experiment (play 250k + SAR-RL 300k + RL+Curr 300k "
        "+ RL-E2E 550k = 1.4M samples) ends in about 2 h with --jobs 2 (measured: 2 h 05 min); "
        "each method's own samples take about 1.3 h of one core. 500 test episodes per env, as "
        "the MyoSuite tutorial (the paper: 1000). Few-shot on the real objects: 100k samples (the "
        "paper does not give its budget; measured: 13 min of SAR-RL), RL-E2E gets play + 100k "
        "(44 min); the whole experiment is 1.85M samples, about 3 h with --jobs 2 (measured without "
        "RL+Curr: 1 h 56 min)"
    ),
)

REORIENT = Recipe(
    name="reorient",
    description="MyoHand: play on Reorient8, SAR-RL on Reorient100, zero-shot on ID, OOD and real objects, "
    "few-shot on real objects",
    play_env="myoHandReorient8-v0",
    train_env="myoHandReorient100-v0",
    n_synergies=20,
    phi=0.66,
    zero_shot=("myoHandReorientID-v0", "myoHandReorientOOD-v0", SET_ENV_ID),
    transfer_envs=(SET_ENV_ID,),
    transfer_methods=(Method.SAR, Method.E2E),
    transfer_synergies=8,
    presets={
        # 20 drops of ~24 steps: ~470 frames, the fit needs 10 x N = 200 distinct
        "smoke": smoke_budget(transfer=600, activation_episodes=20, eval_episodes=3),
        "quick": _QUICK,
        "fast": fast_budget(
            _QUICK,
            why=(
                "quick's samples and evaluations with the agent picked by the time-to-result "
                "measurement on Reorient8 (docs/performance.md, the rule's pick of 2026-12-24): CrossQ at "
                "a quarter of its widths, the candidate that reached the SAC quick default's final "
                "success in the least time (samples x cost per sample side by side) and learned no "
                "worse per sample after 50k samples. The same samples as quick: the "
                "curves were measured on Reorient8, not on this recipe's Reorient100 runs, so they do not "
                "say that fewer would do, and equal samples keep the two presets comparable"
            ),
        ),
        "paper-samples": Budget(
            play=1_000_000,
            train=2_000_000,
            transfer=100_000,
            agent=QUICK_AGENT,
            curve_every=50_000,
            activation_episodes=1000,
            eval_episodes=500,
            checkpoint_every=50_000,
            why=(
                "the paper's sample budgets (play 1M, SAR-RL and RL+Curr 2M each, RL-E2E 3M) with the quick "
                "agent (4 envs, 0.25 updates per sample): a quarter of the paper's updates per sample, so "
                "about 9 h of wall-clock on two cores at ~140 samples/s per core instead of ~29 h per "
                "method. The first test of the headline (SAR-RL > 70% vs < 20% on Reorient100) at its own "
                "sample budget; few-shot on the real objects as at quick (100k)"
            ),
        ),
        "paper": Budget(
            play=1_000_000,
            train=2_000_000,
            transfer=1_000_000,
            agent=AgentConfig(),
            activation_episodes=1000,
            eval_episodes=1000,
            checkpoint_every=50_000,
            curve_every=50_000,
            why=(
                "the paper's budgets (play 1M, train 2M) and its one env at one update per sample; the paper "
                "does not state its few-shot budget on the real objects: 1M is our choice"
            ),
        ),
    },
)
