# The reorient experiment and its ablations at the paper's budgets, 3 seeds (docs/sweeps.md).
#   sar sweep examples/sweeps/reorient-paper.yaml --dry-run                  # the plan
#   sar sweep examples/sweeps/reorient-paper.yaml --backend ray --address HEAD:6379
name: reorient-paper
out: /shared/sar-results        # every node must see this path (a shared file system)
preset: paper
seeds: [0, 1, 2]
resources: {cpus: 1, gpus: 0}   # per training run; one SAC update barely uses a second core
retries: 3
runs:
  - experiment: reorient        # play, synergies, SAR-RL / RL-E2E / RL+Curr, zero-shot, few-shot
    methods: [sar, e2e, curr]
  - experiment: reorient-phi    # SAR-RL trained at each phi (0.66 is the run above)
    phi: [0.0, 0.2, 0.4, 0.66, 0.8, 1.0]
  - experiment: reorient-phi-posthoc
  - experiment: reorient-first-last
  - experiment: reorient-random
