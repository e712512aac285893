"""Fault soak: a real training run on myoHandReorient8-v0 killed with SIGKILL 20 times, its newest
checkpoint damaged after 3 of the kills, resumed each time, then compared with an uninterrupted run.

    python benchmarks/fault_soak.py --out runs/soak [--kills 20] [--damage 3] [--seed 0]

The soaked run is an ordinary ``sar train`` run (small networks, one env, a checkpoint every 300 samples, a
metrics row every episode) in ``OUT/soak``; the uninterrupted one, same config and seed, in ``OUT/clean``.
Kills: 14 of 20 at a random moment (the soak waits until the run has logged past a random step drawn a
little beyond its last checkpoint, then SIGKILLs it; a wait on the run's own rows, not on a clock), and 6
while a checkpoint is being written (the child stops itself with SIGSTOP inside ``save_checkpoint`` after
writing everything but the manifest; the soak then SIGKILLs it). After 3 of the kills the newest checkpoint
is damaged (model.zip truncated to half, replay_buffer.npz deleted, rng.json cut short), which the resume
must detect and fall back from; a damage falls on the first kill at or after its drawn one where the run
has two checkpoints (right after a fallback it has one: with K = 2 kept, a second damage before the next
checkpoint has nothing to fall back to, which is K's limit, not a fault to soak). Each resume is
``sar train --config OUT/soak/config.yaml --resume``.

Prints one JSON object (the last line; also ``OUT/fault_soak.json``): per kill its kind, the step it
reached, the step it resumed from, whether it fell back; the final step, samples repeated (trained again
after a kill) and lost (missing from the replay buffer), fallbacks taken, and whether config, metrics (no
step twice) and buffer size agree with the uninterrupted run. Target: everything ends, at most 2
checkpoint intervals repeated per fault, no metrics row twice, nothing lost.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from sar.provenance import measured_with

ENV = "myoHandReorient8-v0"
EVERY = 300
SAFETY_S = 600.0
"""Only a guard against a hung child: every wait is on an event (a row, a stopped process)."""

_CHILD = """
import os, signal, sys
import sar.checkpoints as ck
real = ck.write_manifest
def stop_then_write(directory):
    if directory.name == "checkpoint.tmp":  # everything but the manifest is written
        os.kill(os.getpid(), signal.SIGSTOP)
    return real(directory)
ck.write_manifest = stop_then_write
from sar.cli import main
sys.argv = ["sar", *sys.argv[1:]]
main()
"""


def _config(out: Path, steps: int, seed: int) -> Path:
    from sar.agents import AgentConfig
    from sar.runconfig import TrainConfig

    agent = AgentConfig(learning_starts=200, net_arch=(64, 64), batch_size=64, buffer_size=50_000)
    cfg = TrainConfig(ENV, steps, seed=seed, agent=agent, checkpoint_every=EVERY, log_every_episodes=1)
    out.mkdir(parents=True, exist_ok=True)
    return cfg.save(out / "soak-config.yaml")


def _last_step(run: Path) -> int:
    from sar.files import last_row

    row = last_row(run / "metrics.csv")
    return int(float(row["step"])) if row else 0


def _start(args: list[str], log: Path, stop_in_write: bool) -> subprocess.Popen:
    code = ["-c", _CHILD] if stop_in_write else ["-m", "sar.cli"]
    with log.open("a") as err:
        return subprocess.Popen([sys.executable, *code, "train", *args, "--threads", "1"],
                                stdout=subprocess.DEVNULL, stderr=err)  # fmt: skip


def _wait(proc: subprocess.Popen, until: Any) -> str:
    """Block until ``until()`` holds ('reached'), the child stops itself ('stopped') or exits ('exited')."""
    deadline = time.monotonic() + SAFETY_S
    while time.monotonic() < deadline:
        pid, status = os.waitpid(proc.pid, os.WUNTRACED | os.WNOHANG)
        if pid and os.WIFSTOPPED(status):
            return "stopped"
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return "exited"
        if until():
            return "reached"
        time.sleep(0.05)
    proc.kill()
    raise SystemExit("a child neither reached its step nor stopped within the guard time")


def _damage(run: Path, how: str) -> None:
    newest = run / "checkpoint"
    if how == "truncate model.zip":
        data = (newest / "model.zip").read_bytes()
        (newest / "model.zip").write_bytes(data[: len(data) // 2])
    elif how == "delete replay_buffer.npz":
        (newest / "replay_buffer.npz").unlink()
    elif how == "cut rng.json":
        text = (newest / "rng.json").read_text()
        (newest / "rng.json").write_text(text[: len(text) // 3])


def main() -> None:
    from sar.checkpoints import buffer_size, checkpoint_dirs, checkpoint_step
    from sar.files import read_table
    from sar.runconfig import TrainConfig

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--damage", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=None, help="samples of the run (default: 450 per kill)")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    steps = args.steps or 450 * args.kills + 2 * EVERY
    soak, clean = args.out / "soak", args.out / "clean"
    for path in (soak, clean):
        if path.exists():
            shutil.rmtree(path)
    config = _config(args.out, steps, args.seed)
    in_write = set(rng.sample(range(args.kills), k=min(6, args.kills)))
    damages = ["truncate model.zip", "delete replay_buffer.npz", "cut rng.json"]
    damaged_at = dict(zip(sorted(rng.sample(range(args.kills), k=min(args.damage, args.kills))),
                          (damages * args.damage)[: args.damage], strict=True))  # fmt: skip
    log = args.out / "soak.log"
    log.unlink(missing_ok=True)  # the fallbacks are counted from this run's lines only
    kills: list[dict[str, Any]] = []
    done_damage: set[int] = set()
    start = time.monotonic()
    first = ["--config", str(config), "--out", str(soak)]
    resume = ["--config", str(soak / "config.yaml"), "--resume"]
    for k in range(args.kills):
        begin = checkpoint_step(soak) or 0
        kind = "during a checkpoint write" if k in in_write else "at a random moment"
        target = begin + rng.randint(50, 2 * EVERY)
        proc = _start(first if k == 0 else resume, log, stop_in_write=k in in_write)
        got = _wait(proc, lambda t=target: _last_step(soak) >= t)
        if got == "exited":
            raise SystemExit(f"kill {k}: the run exited ({proc.returncode}) before it was killed; see {log}")
        reached = _last_step(soak)
        proc.kill()
        proc.wait()
        # the newest complete checkpoint the next resume finds (a kill in a write left only checkpoint.tmp)
        record = {
            "kill": k,
            "kind": kind,
            "reached_step": reached,
            "checkpoint_before": checkpoint_step(soak),
        }
        due = [d for d in sorted(damaged_at) if d <= k and d not in done_damage]
        if due and len(checkpoint_dirs(soak)) >= 2:  # a fallback needs a previous checkpoint to go to
            done_damage.add(due[0])
            _damage(soak, damaged_at[due[0]])
            record["damaged"] = damaged_at[due[0]]
        kills.append(record)
    before = log.read_text()
    final = subprocess.run([sys.executable, "-m", "sar.cli", "train", *resume, "--threads", "1"],
                           capture_output=True, text=True)  # fmt: skip
    with log.open("a") as f:
        f.write(final.stderr)
    soak_s = time.monotonic() - start
    clean_run = subprocess.run([sys.executable, "-m", "sar.cli", "train", "--config", str(config), "--out",
                                str(clean), "--threads", "1"], capture_output=True, text=True)  # fmt: skip
    # the resumes that fell back, in order: "... resuming from the previous good checkpoint (step S)"
    warnings = [line for line in (before + final.stderr).splitlines() if "previous good checkpoint" in line]
    fallback_steps = [int(w.rsplit("step ", 1)[1].rstrip(")")) for w in warnings]
    for record in kills:  # trained twice: from where the next resume starts to where this kill struck
        start_next = record["checkpoint_before"] or 0
        if "damaged" in record and fallback_steps:
            start_next = record["fell_back_to"] = fallback_steps.pop(0)
        record["resumed_from"] = start_next
        record["repeated"] = max(record["reached_step"] - start_next, 0)
    repeated = [r["repeated"] for r in kills]
    rows = read_table(soak / "metrics.csv")
    metric_steps = [int(float(r["step"])) for r in rows]
    done = (soak / "done.json").is_file()
    final_step = json.loads((soak / "done.json").read_text())["num_timesteps"] if done else None
    soak_buffer = buffer_size(soak / "final") if done else None
    clean_buffer = buffer_size(clean / "final") if (clean / "done.json").is_file() else None
    result = {
        "provenance": measured_with(Path(__file__).parent),
        "env": ENV, "kills": len(kills), "damaged": len(done_damage), "checkpoint_every": EVERY,
        "steps": steps, "ended": done and final.returncode == 0, "final_step": final_step,
        "samples_repeated": sum(repeated), "most_repeated_per_fault": max(repeated, default=0),
        "samples_lost": (final_step - soak_buffer) if done else None,
        "fallbacks_taken": len(warnings),
        "config_same_as_uninterrupted": TrainConfig.load(soak / "config.yaml").same_learning(
            TrainConfig.load(clean / "config.yaml")),
        "metrics_step_twice": len(metric_steps) - len(set(metric_steps)),
        "metrics_rows": len(rows),
        "buffer_size": {"soaked": soak_buffer, "uninterrupted": clean_buffer},
        "uninterrupted_ended": clean_run.returncode == 0,
        "soak_wall_s": round(soak_s, 1), "per_kill": kills,
    }  # fmt: skip
    result["target_met"] = bool(
        result["ended"] and result["uninterrupted_ended"] and result["most_repeated_per_fault"] <= 2 * EVERY
        and result["metrics_step_twice"] == 0 and result["samples_lost"] == 0
        and soak_buffer == clean_buffer and result["config_same_as_uninterrupted"]
        and result["fallbacks_taken"] == len(done_damage) == args.damage
    )  # fmt: skip
    (args.out / "fault_soak.json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result))


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)
    main()
