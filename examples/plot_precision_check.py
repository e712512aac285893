"""Evaluated success of two `sar train` runs (fp32/ and bf16/ under one folder) against samples and time.

Usage: python examples/plot_precision_check.py runs/bf16check docs/performance/bf16check.png
"""

import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

root, out = Path(sys.argv[1]), Path(sys.argv[2])
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for name, colour in (("fp32", "0.4"), ("bf16", "tab:blue")):
    rows = list(csv.DictReader(open(root / name / "evals.csv")))
    s = [float(r["eval/success_any"]) for r in rows]
    axes[0].plot([int(r["step"]) / 1e3 for r in rows], s, marker=".", color=colour, label=name)
    axes[1].plot([float(r["time/train_s"]) / 60 for r in rows], s, marker=".", color=colour, label=name)
axes[0].set_xlabel("samples (thousands)")
axes[1].set_xlabel("training wall-clock (minutes, one pinned core each)")
for ax in axes:
    ax.set_ylabel("evaluated success, any step (50 episodes)")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.grid(alpha=0.3)
fig.suptitle("myoHandReorient8-v0, 4 envs x 0.25 updates/sample: fp32 vs bf16 matrix products (1 seed)")
fig.tight_layout()
fig.savefig(out, dpi=120)
print("saved", out)
