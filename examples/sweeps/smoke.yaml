# Four tiny training runs (CI's sweep): play, synergies, SAR-RL at phi 0.66, 0.33 and 1, with evaluations.
#   sar sweep examples/sweeps/smoke.yaml --out runs/                        # about a minute on 2 cores
name: smoke
preset: smoke
seeds: [0]
runs:
  - experiment: reorient-phi
    phi: [0.33, 1.0]
