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
    - 256
    - 256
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
  learning_rate: 4.312942942181897e-05
  buffer_size: 300000
  batch_size: 64
  gamma: 0.9993690356415454
  tau: 0.0016416260282479576
  learning_starts: 2000
  train_freq: 8
  gradient_steps: 8
  ent_coef: auto
run:
  algo: sac
  residual: fohflc
  seed: 116
  timesteps_requested: 50000
  timesteps: 50000
  n_envs: 1
  vec_env: native
  command: search-rl trial 16
