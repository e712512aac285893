"""Time to a result: wall-clock until the evaluated success on myoHandReorient8-v0 reaches a target, for
the reference configuration and for our default, trained side by side (one pinned core each).

    python benchmarks/time_to_result.py --out runs/time-to-result [--hours 2] [--target 0.5]

- reference: the MyoSuite SAR tutorial's SAC settings (one env, one update per sample, float32) in our
  training loop (which updates after every step rather than after every episode: the same number of
  updates, spread evenly);
- ours: the agent of the `quick` presets (``sar.experiments.recipe.QUICK_AGENT``: 4 envs, 0.25 updates
  per sample) with float32 products;
- ours_bf16: the same with bfloat16 products, after ours on the same core: what the presets' precision
  ``auto`` picks on CPUs with AMX / AVX512-BF16, such as the one these numbers come from.

"Reached" means two evaluations in a row at or above the target (one 100-episode evaluation has a standard
error of ~0.05 near 0.5), and the time is the first of the two. Evaluations are spaced about equally in
wall-clock: every 10k samples for the reference and every 50k for ours (about 5x the samples per second).

Both are ordinary `sar train` runs with evaluations during training (``--eval-every``; the same 100
episodes each time), so they checkpoint, and running the same command again after an interruption resumes
them and goes on until each has trained ``--hours`` of wall-clock (``time/train_s``, evaluations excluded).
Then it writes ``OUT/time_to_result.json`` and ``OUT/time_to_result.png`` (success against wall-clock and
against samples) and prints the JSON (last line).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path
from typing import Any

ENV = "myoHandReorient8-v0"
EVAL_EPISODES = 100


def configs() -> dict[str, dict[str, Any]]:
    from sar.experiments.recipe import QUICK_AGENT

    quick = QUICK_AGENT
    return {
        "reference": {
            "n_envs": 1,
            "updates_per_step": 1.0,
            "precision": "fp32",
            "eval_every": 10_000,
            "steps": 400_000,
        },
        "ours": {
            "n_envs": quick.n_envs,
            "updates_per_step": quick.updates_per_step,
            "precision": "fp32",
            "eval_every": 25_000,
            "steps": 3_000_000,
        },
        "ours_bf16": {
            "n_envs": quick.n_envs,
            "updates_per_step": quick.updates_per_step,
            "precision": "bf16",
            "eval_every": 25_000,
            "steps": 3_000_000,
        },
    }


def trained_s(run: Path) -> float:
    """Wall-clock trained so far (evaluations excluded), from the last checkpoint or the finished run."""
    for name in ("done.json", "checkpoint/state.json"):
        path = run / name
        if path.is_file():
            data = json.loads(path.read_text())
            return float(data.get("wall_clock_s", data.get("elapsed_s", 0.0))) - float(data.get("eval_s", 0))
    return 0.0


def start(name: str, cfg: dict[str, Any], run: Path, core: int, seed: int) -> subprocess.Popen:
    command = [
        sys.executable, "-m", "sar.cli", "train", ENV, "--out", str(run), "--seed", str(seed),
        "--steps", str(cfg["steps"]), "--n-envs", str(cfg["n_envs"]),
        "--updates-per-step", str(cfg["updates_per_step"]), "--precision", cfg["precision"],
        "--eval-every", str(cfg["eval_every"]), "--eval-episodes", str(EVAL_EPISODES),
        "--checkpoint-every", "25000",
    ]  # fmt: skip
    if (run / "config.yaml").is_file():
        command.append("--resume")
    run.mkdir(parents=True, exist_ok=True)
    log = open(run.parent / f"{name}.log", "a")  # the child holds it
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cores = sorted(os.sched_getaffinity(0))
    return subprocess.Popen(
        command, stdout=log, stderr=log, env=env,
        preexec_fn=lambda: os.sched_setaffinity(0, [cores[core % len(cores)]]),
    )  # fmt: skip


def first_reaching(evals: list[dict[str, str]], target: float) -> dict[str, float] | None:
    """The first of two evaluations in a row at or above ``target``."""
    for r, following in pairwise(evals):
        if min(float(r["eval/success_any"]), float(following["eval/success_any"])) >= target:
            return {"time_s": float(r["time/train_s"]), "samples": int(r["step"])}
    return None


def success_at(evals: list[dict[str, str]], seconds: float) -> float | None:
    """The last evaluated success at or before ``seconds`` of training."""
    before = [r for r in evals if float(r["time/train_s"]) <= seconds]
    return float(before[-1]["eval/success_any"]) if before else None


def success_at_step(evals: list[dict[str, str]], step: int) -> float | None:
    """The evaluated success at exactly ``step`` samples, if an evaluation fell there."""
    return next((float(r["eval/success_any"]) for r in evals if int(r["step"]) == step), None)


def level_comparison(curves: dict[str, list[dict[str, str]]], last: int = 3) -> dict[str, Any]:
    """The reference's success level (the mean of its last ``last`` evaluations: single 100-episode
    evaluations of one policy swing by +-0.1 here), when it first reached it (two evaluations in a row),
    and when each other configuration first did, as a fraction of the reference's time."""
    ref = curves["reference"]
    level = sum(float(r["eval/success_any"]) for r in ref[-last:]) / min(last, len(ref))
    reached = {name: first_reaching(c, level) for name, c in curves.items()}
    ref_time = reached["reference"]["time_s"] if reached["reference"] else None
    total = float(ref[-1]["time/train_s"])
    return {
        "level": level,
        "how": f"mean of the reference's last {last} evaluations; reached: two in a row >= level",
        "reached": reached,
        "fraction_of_reference_time_to_level": {
            name: (r["time_s"] / ref_time if r and ref_time else None) for name, r in reached.items()
        },
        "fraction_of_reference_total_time": {
            name: (r["time_s"] / total if r else None) for name, r in reached.items()
        },
    }


def plot(curves: dict[str, list[dict[str, str]]], target: float, level: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    colours = {"reference": "0.35", "ours": "tab:blue", "ours_bf16": "tab:cyan"}
    labels = {"reference": "reference: 1 env, 1 update/sample, fp32", "ours": "ours: 4 envs, 0.25, fp32",
              "ours_bf16": "ours: 4 envs, 0.25, bf16 (presets' auto here)"}  # fmt: skip
    for name, evals in curves.items():
        t = [float(r["time/train_s"]) / 60 for r in evals]
        n = [int(r["step"]) / 1e3 for r in evals]
        s = [float(r["eval/success_any"]) for r in evals]
        axes[0].plot(t, s, marker=".", color=colours[name], label=labels[name])
        axes[1].plot(n, s, marker=".", color=colours[name], label=labels[name])
    for ax, xlabel in zip(
        axes, ("training wall-clock (minutes, one pinned core each)", "samples (thousands)"), strict=True
    ):
        ax.axhline(target, color="0.7", ls="--", lw=1, label=f"target {target:g}")
        ax.axhline(level, color="0.35", ls=":", lw=1, label=f"reference's level {level:.2f}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"success, {EVAL_EPISODES} evaluation episodes")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(f"Time to a result on {ENV}: reference configuration vs ours (1 seed each)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".svg"))


def main() -> None:
    from sar.files import read_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--hours", type=float, default=2.0, help="the reference's training wall-clock at most"
    )
    parser.add_argument("--ours-hours", type=float, default=0.75, help="our default's training wall-clock")
    parser.add_argument("--target", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cfgs = configs()
    budget = {name: (args.hours if name == "reference" else args.ours_hours) * 3600 for name in cfgs}
    runs = {name: args.out / name for name in cfgs}
    cores = {"reference": 0, "ours": 1, "ours_bf16": 1}  # ours, then its bf16 variant, on the second core

    def reached(name: str) -> bool:
        evals = read_table(runs[name] / "evals.csv")
        return name == "reference" and first_reaching(evals, args.target) is not None

    def finished(name: str) -> bool:
        done = (runs[name] / "done.json").is_file()
        return reached(name) or trained_s(runs[name]) >= budget[name] or done

    queues = {core: [n for n in cfgs if cores[n] == core and not finished(n)] for core in set(cores.values())}
    procs: dict[str, subprocess.Popen] = {}
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    failed = []
    while any(queues.values()) or procs:
        for core, queue in queues.items():
            if queue and not any(cores[n] == core for n in procs) and not stop["now"]:
                name = queue.pop(0)
                procs[name] = start(name, cfgs[name], runs[name], core, args.seed)
        time.sleep(5)
        for name, proc in list(procs.items()):
            metrics = read_table(runs[name] / "metrics.csv")  # a row every 20 episodes: a fine-grained clock
            spent = float(metrics[-1].get("time/train_s") or 0.0) if metrics else 0.0
            if proc.poll() is not None:
                if proc.returncode != 0:
                    failed.append(name)
                del procs[name]
            elif stop["now"] or spent >= budget[name] or reached(name):
                proc.send_signal(signal.SIGTERM)  # evaluates nothing more, checkpoints, exits
                proc.wait()
                del procs[name]
        if stop["now"] and not procs:
            sys.exit("stopped; run the same command again to resume")
    if failed:
        sys.exit(f"{', '.join(failed)} failed; see {args.out}/<name>.log")
    curves = {name: read_table(run / "evals.csv") for name, run in runs.items()}
    if not all(curves.values()):
        sys.exit("a run has no evaluations yet; run the same command again")
    horizon = min(float(c[-1]["time/train_s"]) for c in curves.values())
    result = {
        "env": ENV,
        "target": args.target,
        "hours": {"reference_at_most": args.hours, "ours and ours_bf16": args.ours_hours},
        "configs": cfgs,
        "reached": {name: first_reaching(c, args.target) for name, c in curves.items()},
        "success_at_equal_wall_clock": {
            "seconds": horizon,
            **{name: success_at(c, horizon) for name, c in curves.items()},
        },
        "final": {
            name: {k: c[-1][k] for k in ("step", "time/train_s", "eval/success_any")} if c else None
            for name, c in curves.items()
        },
        "reference_level": level_comparison(curves),
        "success_at_equal_samples": {
            f"{n // 1000}k": {name: success_at_step(c, n) for name, c in curves.items()}
            for n in (50_000, 100_000, 150_000, 200_000, 250_000)
        },
    }
    (args.out / "time_to_result.json").write_text(json.dumps(result, indent=1))
    plot(curves, args.target, result["reference_level"]["level"], args.out / "time_to_result.png")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
