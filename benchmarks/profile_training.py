"""Where a training run's time goes: cProfile over a short run of our loop, grouped by what it is.

Trains SAR-RL on myoHandReorient100-v0 (20 synergies, phi 0.66) with the quick preset's agent for
``--samples`` samples after a ``--warmup`` of random actions, one torch thread, and reports the share of
the run spent in each part (of the whole call: setup, warm-up and saving included). Everything that is
neither the gradient update nor the env is overhead to remove.

    python benchmarks/profile_training.py [--samples 4000] [--precision fp32|bf16]

Prints one JSON object (the last line): seconds and share per part, and the top functions by own time.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import throughput  # benchmarks/ is not a package

from sar.provenance import measured_with

# (label, file suffix, function name): cumulative time of these functions, outermost first
PARTS = [
    ("gradient updates (SAC.train)", "stable_baselines3/sac/sac.py", "train"),
    ("env step, all wrappers (DummyVecEnv.step_wait)", "vec_env/dummy_vec_env.py", "step_wait"),
    ("  of which MuJoCo physics (mj_step)", "~", "<built-in method mujoco._functions.mj_step>"),
    ("  of which synergy decoding (SynergyActionWrapper.action)", "sar/wrappers.py", "action"),
    ("observation normalisation (VecNormalize)", "vec_env/vec_normalize.py", "normalize_obs"),
    ("acting: policy forward for the next action", "common/off_policy_algorithm.py", "_sample_action"),
    ("storing transitions (replay buffer)", "common/off_policy_algorithm.py", "_store_transition"),
    ("our callback (metrics, progress bar)", "sar/train.py", "_on_step"),
    ("checkpoints", "sar/train.py", "save_checkpoint"),
    ("final save", "sar/train.py", "_save_final"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--samples", type=int, default=4000)
    parser.add_argument("--warmup", type=int, default=2000)
    parser.add_argument("--precision", default="fp32")
    args = parser.parse_args()
    throughput.quiet()
    import torch

    from sar.agents import AgentConfig
    from sar.experiments.reorient import REORIENT
    from sar.train import TrainConfig, train

    torch.set_num_threads(1)
    agent = {**REORIENT.budget("quick").agent.to_dict(), "learning_starts": args.warmup}
    agent["precision"] = args.precision
    with tempfile.TemporaryDirectory() as tmp:
        basis, _ = throughput.get_basis(Path(tmp))
        config = TrainConfig(
            env_id=throughput.ENV,
            steps=args.warmup + args.samples,
            method="sar",
            agent=AgentConfig(**agent),
            synergies=str(basis),
            phi=throughput.PHI,
            checkpoint_every=10**9,
        )
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.enable()
        train(config, Path(tmp) / "run")
        profiler.disable()
        total = time.perf_counter() - start
    stats = pstats.Stats(profiler).stats  # {(file, line, name): (cc, nc, tottime, cumtime, callers)}
    parts = {}
    for label, suffix, name in PARTS:
        cum = sum(v[3] for (f, _, n), v in stats.items() if f.endswith(suffix) and n == name)
        parts[label] = {"s": round(cum, 2), "share": round(cum / total, 3)}
    top = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:15]
    result = {
        "samples_after_warmup": args.samples,
        "warmup_samples": args.warmup,
        "precision": args.precision,
        "agent": agent,
        "total_s": round(total, 2),
        "parts": parts,
        "top_own_time": [
            {"function": f"{Path(f).name}:{n}", "s": round(v[2], 2), "calls": v[1]} for (f, _, n), v in top
        ],
        "machine": throughput.machine(),
        "provenance": measured_with(Path(__file__).parent),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
