"""Copy the small, reviewable result files of a `sar run` experiment into a folder (never checkpoints).

Usage: python examples/export_results.py runs/reorient/quick docs/results/reorient-quick [--finished]

With --finished, a training run that has not finished (a config.yaml without done.json: a sweep is still
training it, or was stopped) is left out with everything under it, so that an export taken while a
campaign runs holds only its finished phases.

Keeps each run's config.yaml, metrics.csv, evals.csv (evaluations during training), contributions.csv
(SAR-RL's synergy shares), done.json, sessions.jsonl (the software and machine of each start and resume) and
eval/*.json (checkpoint evaluations included), the synergy phase's fit.json, synergies.npz (a few kB) and
activations.npz (the kept frames the synergies were fitted on, float32: ~1.5 MB for 10k frames of the hand;
the random and first/last ablations derive their bases from it, so a results folder seeded from an export
can still run them), a derived basis's basis.json, and the experiment's summary.csv and experiment.json (the
command that made it). Model weights, replay buffers and TensorBoard logs stay where they are.
`sar sweep --mirror DIR` keeps the same copies up to date as each phase finishes (sar.mirror).
"""

from __future__ import annotations

import sys
from pathlib import Path

from sar.mirror import copy_small_files


def main() -> None:
    finished = "--finished" in sys.argv[1:]
    args = [a for a in sys.argv[1:] if a != "--finished"]
    if len(args) != 2 or any(a.startswith("-") for a in args):
        sys.exit(__doc__.split("\n\n")[1])
    src, dest = Path(args[0]), Path(args[1])
    if not src.is_dir():
        sys.exit(f"{src}: no such experiment folder (give e.g. runs/reorient/quick)")
    copied = copy_small_files(src, dest, finished=finished)
    print(f"copied {len(copied)} files to {dest}")


if __name__ == "__main__":
    main()
