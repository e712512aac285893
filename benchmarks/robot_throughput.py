"""Training speed of the robot envs at the `quick` agent settings, beside the MyoHand's, in one run.

Each env trains end to end (SAC, the quick preset's 4 envs x 0.25 updates per sample, its precision) for
``--steps`` samples in its own process pinned to one core with one torch thread, one env per core at once;
samples/s is measured from the first metrics row after the random warm-up (``learning_starts``) to the last,
so it counts the updates. The ratio to myoHandReorient100-v0 (the env whose speed sized the MyoHand's
quick preset) is what to read on a shared machine. Prints JSON.

    python benchmarks/robot_throughput.py --steps 20000 --out docs/robots/throughput.json
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from throughput import emit, machine  # the benchmarks' machine description and JSON output

from sar.provenance import measured_with

ENVS = (
    "myoHandReorient100-v0",
    "HandManipulateEggRotate-v1",
    "sarShadowReorient100-v0",
    "Humanoid-v5",
)


def _train(env_id: str, steps: int, out: str, core: int) -> None:
    os.sched_setaffinity(0, [core])
    import torch

    torch.set_num_threads(1)
    from sar.experiments.recipe import QUICK_AGENT
    from sar.train import Method, TrainConfig, train

    config = TrainConfig(env_id=env_id, steps=steps, method=Method.E2E, seed=0, agent=QUICK_AGENT,
                         checkpoint_every=10 * steps)  # fmt: skip
    train(config, out)


def _rate(metrics: Path) -> dict[str, float]:
    from sar.agents import AgentConfig

    with metrics.open() as f:
        rows = [(int(float(r["step"])), float(r["time/train_s"])) for r in csv.DictReader(f)]
    after = [r for r in rows if r[0] > AgentConfig().learning_starts]
    if len(after) < 2:
        raise SystemExit(f"{metrics}: too few rows after the warm-up to time; raise --steps")
    start, end = after[0], after[-1]
    return {"samples_per_s": round((end[0] - start[0]) / (end[1] - start[1]), 1), "from_step": start[0],
            "to_step": end[0]}  # fmt: skip


def measure(envs: list[str], steps: int) -> dict[str, dict[str, float]]:
    """Train each env in its own process, one per core at a time (so every env shares the machine alike)."""
    cores = sorted(os.sched_getaffinity(0))
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for first in range(0, len(envs), len(cores)):
            batch = envs[first : first + len(cores)]
            procs = []
            for env_id, core in zip(batch, cores, strict=False):
                out = str(Path(tmp) / env_id)
                proc = mp.get_context("spawn").Process(target=_train, args=(env_id, steps, out, core))
                proc.start()
                procs.append((env_id, proc, out))
            for env_id, proc, out in procs:
                proc.join()
                if proc.exitcode != 0:
                    raise SystemExit(f"{env_id}: training failed (exit {proc.exitcode})")
                results[env_id] = _rate(Path(out) / "metrics.csv")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--envs", default=",".join(ENVS))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    results = measure(args.envs.split(","), args.steps)
    base = results.get(ENVS[0], {}).get("samples_per_s")
    for result in results.values():
        if base:
            result["ratio_to_myohand"] = round(result["samples_per_s"] / base, 2)
    report = {
        "benchmark": "robot_throughput",
        "command": " ".join(["python", *sys.argv]),
        "machine": machine(),
        "provenance": measured_with(Path(__file__).parent),
        "settings": "SB3 SAC, quick agent (4 envs x 0.25 updates/sample, precision auto), 1 core, 1 thread "
        "per env, one env per core at once",
        "results": results,
    }
    emit(report, args.out)


if __name__ == "__main__":
    main()
