"""Copy the small, reviewable result files of a `sar run` experiment into a folder (never checkpoints).

Usage: python examples/export_results.py runs/reorient/quick docs/results/reorient-quick

Keeps each run's config.yaml, metrics.csv, evals.csv (evaluations during training), contributions.csv
(SAR-RL's synergy shares), done.json and eval/*.json (checkpoint evaluations included), the
synergy phase's fit.json, synergies.npz (a few kB) and activations.npz (the kept frames the synergies were
fitted on, float32: ~1.5 MB for 10k frames of the hand; the random and first/last ablations derive their
bases from it, so a results folder seeded from an export can still run them), a derived basis's
basis.json, and the experiment's summary.csv and experiment.json (the command that made it). Model
weights, replay buffers and TensorBoard logs stay where they are.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

KEEP = (
    "config.yaml", "metrics.csv", "evals.csv", "contributions.csv", "done.json", "fit.json", "synergies.npz",
    "activations.npz", "basis.json", "summary.csv", "experiment.json", "eval/*.json",
)  # fmt: skip


def export(src: Path, dest: Path) -> list[Path]:
    """Copy every file under ``src`` matching :data:`KEEP` (relative to its run folder) to ``dest``."""
    copied = []
    for pattern in KEEP:
        for path in sorted(src.rglob(pattern)):
            if "checkpoint" in path.parent.name or "final" in path.parent.parts[len(src.parts) :]:
                continue
            target = dest / path.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
            copied.append(target)
    return copied


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit(__doc__.split("\n\n")[1])
    src, dest = Path(sys.argv[1]), Path(sys.argv[2])
    if not src.is_dir():
        sys.exit(f"{src}: no such experiment folder (give e.g. runs/reorient/quick)")
    copied = export(src, dest)
    print(f"copied {len(copied)} files to {dest}")


if __name__ == "__main__":
    main()
