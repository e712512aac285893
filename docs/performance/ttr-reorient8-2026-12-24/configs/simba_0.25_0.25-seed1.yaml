env_id: myoHandReorient8-v0
steps: 300000
method: play
seed: 1
agent:
  algo: simba
  net_arch:
  - 32
  critic_arch:
  - 128
  - 128
  learning_rate: 0.0001
  lr_schedule: constant
  learning_starts: 3000
  batch_size: 256
  tau: 0.005
  weight_decay: 0.01
  policy_delay: 1
  ent_coef_init: 0.01
  target_entropy_scale: 0.5
  n_critics: 1
  gamma: 0.98
  buffer_size: 300000
  n_envs: 4
  updates_per_step: 0.25
  normalize_obs: true
  clip_obs: 10.0
  precision: auto
  device: auto
synergies: null
phi: 0.66
decoding: null
init_from: null
checkpoint_every: 25000
keep_replay_buffer: true
eval_every: 25000
eval_episodes: 100
log_every_episodes: 20
