"""Evaluation in one process against evaluation split across worker processes (sar.evalpool), side by side.

Evaluates one run's deterministic policy on ``--episodes`` episodes of one env, first in one process, then
with ``--workers`` processes (one core each), and checks that the per-episode records are equal. Prints
JSON: seconds of each, their ratio, the mean episode length (a trained Reorient100 policy's episodes last
42-48 steps; a barely trained one drops the object after ~20, which makes evaluation look cheaper), and
whether the records match. Give it a trained run (``--checkpoint``: its latest checkpoint, e.g. of a
copy of a run still training):

    python benchmarks/eval_workers.py RUN --env myoHandReorient100-v0 --episodes 1000 --workers 2
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sar.provenance import measured_with

sys.path.insert(0, str(Path(__file__).parent))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("run", type=Path, help="a finished run directory (with final/)")
    parser.add_argument("--checkpoint", action="store_true", help="evaluate its latest checkpoint instead")
    parser.add_argument("--env", default="myoHandReorient100-v0")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    from sar.runs import Run, evaluate_run

    run = Run.open(args.run)
    timings = {}
    results = {}
    # the split first: in a process that has not imported torch yet, the workers are forked (sar.evalpool)
    for name, workers in (("workers", args.workers), ("serial", 1)):
        start = time.perf_counter()
        results[name] = evaluate_run(
            run,
            args.env,
            args.episodes,
            args.seed,
            workers=workers,
            output=Path(f"/tmp/eval_{name}.json"),
            which="checkpoint" if args.checkpoint else "final",
        )
        timings[name] = time.perf_counter() - start
    from throughput import emit, machine  # imports torch

    serial = results["serial"]
    emit(
        {
            "benchmark": "eval_workers",
            "run": str(args.run),
            "policy": "checkpoint" if args.checkpoint else "final",
            "step": run.fingerprint("checkpoint" if args.checkpoint else "final").get("step"),
            "env": args.env,
            "episodes": args.episodes,
            "workers": args.workers,
            "serial_s": round(timings["serial"], 2),
            "workers_s": round(timings["workers"], 2),
            "speedup": round(timings["serial"] / timings["workers"], 2),
            "records_equal": results["workers"].episodes == serial.episodes,
            "mean_episode_length": round(serial.mean_length, 1),
            "success_any": serial.success_any,
            "machine": machine(),
            "command": "python " + " ".join(sys.argv),
            "provenance": measured_with(Path(__file__).parent),
        },
        args.out,
    )


if __name__ == "__main__":
    main()
