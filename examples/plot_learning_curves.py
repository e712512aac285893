"""Training curves of one seed of a `sar run` experiment, samples counted from the start of play.

Usage: python examples/plot_learning_curves.py runs/reorient/quick/seed0 docs/results/reorient-quick-seed0.png

Each curve is the run's `train/success_any` column of metrics.csv (the share of the last 100 training
episodes in which `solved` held at some step; stochastic actions, so not the evaluation numbers). SAR-RL and
RL+Curr are drawn after the play run's samples, which they build on. Colours follow the paper: SAR-RL blue,
RL+Curr orange, RL-E2E green. (The report issue will replace this with multi-seed figures.)
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

STYLE = {
    "play": ("play (on the play task)", "0.5"),
    "sar": ("SAR-RL", "tab:blue"),
    "curr": ("RL+Curr", "tab:orange"),
    "e2e": ("RL-E2E", "tab:green"),
}


def _curve(run: Path, column: str) -> tuple[list[float], list[float]]:
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    return [float(r["step"]) for r in rows], [float(r[column]) for r in rows]


def main(seed_dir: Path, output: Path) -> None:
    play_steps = 0.0
    fig, ax = plt.subplots(figsize=(7, 4))
    for name in ("play", "sar", "curr", "e2e"):
        run = seed_dir / name
        if not (run / "metrics.csv").is_file():
            continue
        steps, values = _curve(run, "train/success_any")
        offset = play_steps if name in ("sar", "curr") else 0.0
        label, colour = STYLE[name]
        ax.plot([s + offset for s in steps], values, label=label, color=colour)
        if name == "play" and steps:
            play_steps = steps[-1]
    ax.axvline(play_steps, color="0.8", linestyle="--", linewidth=1)
    ax.set_xlabel("samples from the start of play")
    ax.set_ylabel("training success (any step, last 100 episodes)")
    ax.set_title(f"{seed_dir.parent.parent.name} / {seed_dir.parent.name} / {seed_dir.name} (1 seed)")
    ax.legend()
    ax.grid(alpha=0.3)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(output, dpi=120)
    print(f"saved {output}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit("usage: python examples/plot_learning_curves.py SEED_DIR OUTPUT.png")
    main(Path(sys.argv[1]), Path(sys.argv[2]))
