env_id: myoLegWalk-v0
steps: 250000
method: sar
seed: 1
agent:
  algo: sac
  net_arch:
  - 400
  - 300
  critic_arch:
  - 400
  - 300
  learning_rate: 0.001
  lr_schedule: linear
  learning_starts: 3000
  batch_size: 256
  tau: 0.02
  weight_decay: 0.0
  policy_delay: 1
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
synergies: /root/sar-results/locomotion/quick/seed1/synergies/synergies.npz
phi: 1.0
decoding: null
init_from: null
checkpoint_every: 25000
keep_replay_buffer: true
eval_every: 25000
eval_episodes: 10
log_every_episodes: 20
precision_source: 'auto: cpu has avx512_bf16'
