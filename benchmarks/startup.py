"""How long a `sar` process takes to start: every CLI command pays its imports before doing anything, and so
does every phase worker of `sar run` / `sar sweep` unless it is forked from a preloaded forkserver.

Times fresh interpreters importing ``sar.cli`` (what every command loads) and ``sar.train`` (what a training
phase loads), interleaved, ``--repeats`` times each, from one or more source trees (``--src``: a checkout's
src/ folder, so two commits can be measured side by side in one run; default: the installed sar). Reports
the median seconds and which heavy packages the import pulled in.

Then, for the sar it imports itself (``--phase-repeats``, 0 to skip): how long the local backend
(:class:`sar.experiments.runner.LocalBackend`, one job) takes from submitting a phase to that phase running
with what a training phase imports first (torch, torch._dynamo, stable-baselines3, MyoSuite, sar.train), with
spawned workers (a fresh interpreter each, as before the forkserver) and with the forkserver's, interleaved.
The forkserver's first phase, which starts the forkserver, is reported apart. Prints one JSON object (last
line).

    python benchmarks/startup.py [--repeats 7] [--phase-repeats 5] [--src OLD/src --src NEW/src]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from sar.experiments.phases import FilePhase  # imports sar.train (torch); the timed children are fresh

MODULES = ("sar.cli", "sar.train")
HEAVY = ("sklearn", "scipy", "torch", "stable_baselines3", "myosuite")


def once(module: str, src: str | None) -> tuple[float, list[str]]:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    code = f"import sys; import {module}; print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return time.perf_counter() - start, done.stdout.split()


@dataclass(frozen=True)
class ImportsPhase(FilePhase):
    """A phase that imports what a training phase imports before its first step, then records the time."""

    def run(self) -> None:
        import myosuite  # noqa: F401
        import stable_baselines3  # noqa: F401
        import torch._dynamo  # noqa: F401  (the first optimizer imports it)

        import sar.train  # noqa: F401

        self.key.write_text(repr(time.time()))


def phase_start(repeats: int) -> dict[str, object]:
    """Seconds from submit to a running phase, spawn against forkserver, interleaved (one job each)."""
    import multiprocessing as mp

    from sar.experiments.runner import LocalBackend
    from sar.experiments.scheduler import schedule

    seconds: dict[str, list[float]] = {"spawn": [], "forkserver": []}
    first = None
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats + 1):
            for kind in ("forkserver", "spawn"):
                backend = LocalBackend(1)
                if kind == "spawn":
                    backend.ctx = mp.get_context("spawn")
                phase = ImportsPhase(Path(tmp) / f"{kind}{i}" / "ran")
                phase.key.parent.mkdir()
                start = time.time()
                schedule([phase], backend, retries=0, poll_s=0.05, show_bar=False)
                took = float(phase.key.read_text()) - start
                if kind == "forkserver" and i == 0:
                    first = took  # it started the forkserver (which imports PRELOAD)
                elif kind == "spawn" and i == 0:
                    continue  # the same number of spawn runs as forkserver runs after the first
                else:
                    seconds[kind].append(took)
    median = {k: statistics.median(v) for k, v in seconds.items()}
    return {
        "repeats": repeats,
        "spawn_median_s": round(median["spawn"], 3),
        "forkserver_median_s": round(median["forkserver"], 3),
        "forkserver_first_s": round(first or 0.0, 3),
        "spawn_over_forkserver": round(median["spawn"] / median["forkserver"], 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].replace("\n", " "))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--src", action="append", help="a src/ folder to import sar from (repeatable)")
    parser.add_argument("--phase-repeats", type=int, default=5, help="phase starts per kind (0: skip)")
    args = parser.parse_args()
    trees = args.src or [None]
    times: dict[tuple[str | None, str], list[float]] = {(t, m): [] for t in trees for m in MODULES}
    loaded: dict[tuple[str | None, str], list[str]] = {}
    for _ in range(args.repeats):  # interleaved: a busy moment hits every variant alike
        for tree in trees:
            for module in MODULES:
                seconds, heavy = once(module, tree)
                times[tree, module].append(seconds)
                loaded[tree, module] = heavy
    from sar.provenance import commit, measured_with

    result = {
        "benchmark": "startup",
        "machine": platform.processor() or platform.machine(),
        "provenance": {**measured_with(Path(__file__).parent), "trees": {t: commit(t) for t in trees if t}},
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "repeats": args.repeats,
        "trees": [
            {
                "src": tree or "installed",
                **{
                    module: {
                        "median_s": round(statistics.median(times[tree, module]), 3),
                        "min_s": round(min(times[tree, module]), 3),
                        "imports": loaded[tree, module],
                    }
                    for module in MODULES
                },
            }
            for tree in trees
        ],
    }
    if args.phase_repeats:
        result["phase_start"] = phase_start(args.phase_repeats)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
