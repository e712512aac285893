#!/usr/bin/env bash
# SAR in four commands, on a CPU, in about a minute: random play on the MyoHand -> activations ->
# synergies (PCA -> FastICA -> [-1, 1] scaling) -> a few episodes of the hand driven through SAR.
# Usage: bash examples/quickstart.sh [OUTPUT_DIR]   (default runs/quickstart)
set -euo pipefail
out="${1:-runs/quickstart}"
mkdir -p "$out"
sar collect myoHandReorient8-v0 --policy random --episodes 200 --seed 0 -o "$out/activations.npz"
sar fit "$out/activations.npz" --n 20 -o "$out/synergies.npz"
sar inspect "$out/synergies.npz" --rows 5
sar rollout myoHandReorient8-v0 --synergies "$out/synergies.npz" --phi 0.66 --episodes 3
