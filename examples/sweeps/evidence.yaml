# The evidence campaign (issue 18): every run behind docs/results.md's claims table, in the order the items
# land. Results live outside the work tree, in ~/sar-results (docs/results.md), so a fresh checkout keeps them.
#   sar sweep examples/sweeps/evidence.yaml --dry-run     # what is done, what resumes, core-hours left
#   nohup nice -n 19 sar sweep examples/sweeps/evidence.yaml --jobs 2 >> ~/sar-results/evidence.log 2>&1 &
#                                                          # nice: foreground work beside it keeps its speed
#   kill -INT <pid>                                        # stops cleanly: running phases checkpoint
# With a checkout at $REPO, each finished phase's small files land in its docs/results/ as it finishes
# (`--mirror`, sar.mirror), so that a session cut off with them uncommitted does not lose them:
#   --mirror locomotion/quick=$REPO/docs/results/locomotion-quick
#   --mirror reorient/quick=$REPO/docs/results/reorient-quick-campaign
#   --mirror reorient/paper-samples=$REPO/docs/results/reorient-paper-samples
#   --mirror locomotion/medium=$REPO/docs/results/locomotion-medium
#   --mirror reorient/fast=$REPO/docs/results/reorient-fast
#   ... --jobs 2 --until 01:55 ...                         # or stops so by itself at the session's end,
#                                                          # starting first what finishes by then
# On a new machine (an empty ~/sar-results): install the campaign's stack and start the same command with
# its --mirror flags: each empty results folder first gets its mirror's finished phases back (since
# 2026-12-24; by hand before: cp -r docs/results/<folder>/. ~/sar-results/<recipe>/<preset>/ for each pair).
# RL+Curr of a seed whose play weights are gone is named by the dry run, with what to delete to train its
# play again:
#   pip install torch==2.13.0 -c examples/sweeps/evidence-constraints.txt -e '.[dev]'
# Presets are never changed mid-campaign (rerun what used an old one). All runs are SAC as the presets ship
# it. Cost: the dry run prints the core-hours left, in all and per folder, from the runs' measured speeds
# (evaluations extra). On 2026-12-23, with items 1 and 2 done, on the 2-core AMD EPYC (85-110 samples/s per
# core for the quick agent): 60.3 core-hours, item 3 (reorient/paper-samples) 20.7, item 4 (reorient/quick)
# 9.0, item 5 (locomotion/medium) 19.6, item 7 (reorient/fast) 11.0. On 2026-12-24, with item 6's entry
# added: 86.3, 43.7 of them held (item 6 32.3 in locomotion/medium's 52.5, item 7 11.4). On the AVX512-BF16
# "AMD EPYC" of 2026-12-24 (bf16, about 2.5x faster): 30.8, 16.6 held (item 3 6.6, item 5 7.6, item 6 12.3,
# item 7 4.3).
name: evidence
out: ~/sar-results
order: file                     # items in the order below; with --until, a free core takes the earliest
                                # entry's phase that can finish by then, one that cannot only when no
                                # phase that can is ready (docs/sweeps.md)
resources: {cpus: 1, gpus: 0}
retries: 3
runs:
  # 1. the first MyoLegs numbers: metres walked on flat ground, zero-shot on rough terrain
  - experiment: locomotion
    preset: quick
    seeds: [0]
    methods: [sar, e2e, curr]
    transfer: false
  # 2. MyoHand at quick, three seeds: Reorient100, zero-shot ID / OOD / real objects, few-shot real objects.
  # RL+Curr first: it continues the play run's weights and replay buffer, which exist only in the results
  # folder (exports keep no weights), so it runs while they are there (added 2026-12-17, mid-item: the same
  # runs, in another order)
  - experiment: reorient
    preset: quick
    seeds: [0, 1, 2]
    methods: [curr]
  # then SAR-RL, which completes a seed's three methods and so its claims rows; the few-shot real-object
  # runs after it (added 2026-12-17, mid-item: the same runs, in another order)
  - experiment: reorient
    preset: quick
    seeds: [0, 1, 2]
    methods: [sar]
    transfer: false
  # then SAR-RL's few-shot real-object runs (100k samples each, the shortest), before RL-E2E's (350k)
  # (added 2026-12-17, mid-item: the same runs, in another order)
  - experiment: reorient
    preset: quick
    seeds: [0, 1, 2]
    methods: [sar]
  - experiment: reorient
    preset: quick
    seeds: [0, 1, 2]
    methods: [sar, e2e, curr]
  # 7. issue 19, item 4: does SAR help a faster learner? reorient at the fast preset (quick's samples,
  # CrossQ at a quarter of its widths, the pick of the time-to-result measurement of 2026-12-24:
  # docs/performance.md), three seeds, no few-shot transfer; RL+Curr right after play, as in item 3. Added
  # last on 2026-12-17 (~4.2M samples); moved here on 2026-12-25, before items 3 and 5's remaining runs
  # (the same runs, in another order): its 7 runs left (3.5 core-hours) finish issue 19 in one sitting,
  # while item 3's and 5's runs need about two hours each and span sittings anyway. Held until that pick
  # (a hold kept --until from filling a free core with its play run: 2026-12-24, stopped at 94 s and
  # deleted); released 2026-12-24 with the pick, before any of its runs.
  - experiment: reorient
    preset: fast
    seeds: [0, 1, 2]
    methods: [curr]
    transfer: false
  - experiment: reorient
    preset: fast
    seeds: [0, 1, 2]
    methods: [sar, e2e, curr]
    transfer: false
  # 3. the paper's sample budgets with the quick agent (a quarter of the paper's updates per sample);
  # RL+Curr right after play, as in item 2
  - experiment: reorient
    preset: paper-samples
    seeds: [0]
    methods: [curr]
    transfer: false
  - experiment: reorient
    preset: paper-samples
    seeds: [0]
    methods: [sar, e2e, curr]
    transfer: false
  # 4. the ablations that test our own claims: our decoding against the tutorial's; SAR against random
  - experiment: reorient-decoding
    preset: quick
    seeds: [0, 1, 2]
  - experiment: reorient-random
    preset: quick
    seeds: [0, 1, 2]
  - experiment: reorient-phi
    preset: quick
    seeds: [0, 1, 2]
    phi: [0.0, 1.0]
  # 5b. item 5's rule read again after the walking direction was corrected on 2026-12-24 (docs/results.md,
  # "The walking direction, corrected"): at quick, SAR-RL (1.49 m) and RL+Curr (1.97 m) walk a mean above
  # 1 m on flat ground, so seeds 1 and 2 run as item 1 (1.25M samples per seed; 3.1 core-hours for both by
  # the dry run of 2026-12-24 on the AVX512-BF16 AMD EPYC). RL+Curr right after play, as in item 2 (added
  # 2026-12-24, before any of their runs). Added last, after item 7; moved here on 2026-12-25, before the
  # medium runs of items 5 and 6 (the same runs, in another order): by the issue's rule these seeds are
  # item 5, and medium, which the wrong sign had sent the campaign to, is kept beside them (docs/results.md);
  # 22.9 core-hours on this AVX2 AMD EPYC against medium's 55 (and 13.8 to train its play run again).
  # After item 3, whose two long runs keep the cores they hold: longest first ends the campaign soonest.
  - experiment: locomotion
    preset: quick
    seeds: [1, 2]
    methods: [curr]
    transfer: false
  - experiment: locomotion
    preset: quick
    seeds: [1, 2]
    methods: [sar, e2e, curr]
    transfer: false
  # 5. read on 2026-12-23 as "no method walked at quick" (item 1's distances then had the wrong sign; with
  # it corrected, 0.97 to 1.97 m forward before falling, docs/results.md; see 5b), so seed 0 at
  # the medium budget (16 envs x 0.25 updates per sample, play and train 1.5M, RL-E2E 3M): ~20 core-hours
  - experiment: locomotion
    preset: medium
    seeds: [0]
    methods: [sar, e2e, curr]
    transfer: false
  # 6. few-shot transfer at medium, seed 0, to the paper's four conditions: hilly, stairs, rough and the
  # diagonal walk (sarLegWalkDiagonal-v0, sar.legs), 500k samples per terrain and method (RL-E2E: play's
  # 1.5M + 500k, the paper's equal-total-samples rule). It plans item 5's runs too, which item 5's entry
  # above leaves unheld, so the hold stops only the transfer runs. Held until
  # item 5 walks (a method above 1 m on flat ground); delete the hold line then, or, if medium does not
  # walk, change the preset here to the budget that does (added 2026-12-24)
  - experiment: locomotion
    preset: medium
    seeds: [0]
    methods: [sar, e2e, curr]
    hold: "item 6: the legs transfer runs wait for item 5 to walk at medium (above 1 m on flat ground, docs/results.md)"
