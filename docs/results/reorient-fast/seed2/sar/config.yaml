env_id: myoHandReorient100-v0
steps: 300000
method: sar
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
  precision: fp32
  device: auto
synergies: /root/sar-results/reorient/fast/seed2/synergies/synergies.npz
phi: 0.66
decoding: null
init_from: null
checkpoint_every: 25000
keep_replay_buffer: true
eval_every: 25000
eval_episodes: 50
log_every_episodes: 20
precision_source: 'auto: cpu has neither amx_bf16 nor avx512_bf16'
