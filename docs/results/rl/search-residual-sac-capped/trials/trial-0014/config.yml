fohflc_gym/TwoLinkArm-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  env_kwargs:
    scenario: nominal
    control_dt: 0.01
    torque_limit: 20.0
  policy_kwargs:
    net_arch:
    - 64
    - 64
  reward_scale: 100.0
  obs_asinh_scale:
    e: 0.01
    de: 0.1
    q: 1.0
    dq: 1.0
    q_ref: 1.0
    dq_ref: 1.0
    ddq_ref: 1.0
    t: 1.0
  residual_scale: 5.0
  learning_rate: 0.0007178796224393767
  buffer_size: 300000
  batch_size: 64
  gamma: 0.9958020884692602
  tau: 0.005270656708868228
  learning_starts: 2000
  train_freq: 6
  gradient_steps: 6
  ent_coef: auto
run:
  algo: sac
  residual: fohflc
  seed: 114
  timesteps_requested: 50000
  timesteps: 20000
  n_envs: 1
  vec_env: native
  command: search-rl trial 14
