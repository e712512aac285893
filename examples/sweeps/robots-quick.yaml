# The three robot recipes at their quick presets, SAR-RL against RL-E2E, seed 0 (docs/robots.md).
#   sar sweep examples/sweeps/robots-quick.yaml --out runs/ --dry-run
#   sar sweep examples/sweeps/robots-quick.yaml --out runs/ --jobs 2     # about 5-6 h on 2 cores
name: robots-quick
preset: quick
seeds: [0]
runs:
  - experiment: shadowhand-transfer
    methods: [sar, e2e]
  - experiment: shadowhand-reorient
    methods: [sar, e2e]
  - experiment: humanoid
    methods: [sar, e2e]
