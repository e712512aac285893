"""How long a `sar` process takes to start: every CLI command and every phase process of `sar run` /
`sar sweep` (a fresh interpreter each) pays its imports before doing anything.

Times fresh interpreters importing ``sar.cli`` (what every command loads) and ``sar.train`` (what a training
phase loads), interleaved, ``--repeats`` times each, from one or more source trees (``--src``: a checkout's
src/ folder, so two commits can be measured side by side in one run; default: the installed sar). Reports
the median seconds and which heavy packages the import pulled in. Prints one JSON object (last line).

    python benchmarks/startup.py [--repeats 7] [--src OLD/src --src NEW/src]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--src", action="append", help="a src/ folder to import sar from (repeatable)")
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
    result = {
        "benchmark": "startup",
        "machine": platform.processor() or platform.machine(),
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
    print(json.dumps(result))


if __name__ == "__main__":
    main()
