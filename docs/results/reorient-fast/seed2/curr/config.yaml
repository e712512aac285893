env_id: myoHandReorient100-v0
steps: 300000
method: curr
seed: 2
agent:
  algo: crossq
  net_arch:
  - 64
  - 64
  critic_arch:
  - 256
  - 256
  learning_rate: 0.001
  lr_schedule: constant
  learning_starts: 3000
  batch_size: 256
  tau: null
  weight_decay: 0.0
  policy_delay: 3
  ent_coef_init: 1.0
  target_entropy_scale: 1.0
  n_critics: 2
  gamma: 0.98
  buffer_size: 300000
  n_envs: 4
  updates_per_step: 0.25
  normalize_obs: true
  clip_obs: 10.0
  precision: bf16
  device: auto
synergies: null
phi: 0.66
decoding: null
init_from: /root/sar-results/reorient/fast/seed2/play
checkpoint_every: 25000
keep_replay_buffer: true
eval_every: 25000
eval_episodes: 50
log_every_episodes: 20
precision_source: 'auto: cpu has avx512_bf16'
