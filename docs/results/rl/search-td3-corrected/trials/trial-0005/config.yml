fohflc_gym/TwoLinkArm-v0:
  n_timesteps: 80000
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
  noise_type: normal
  noise_std: 0.9527782608601156
  residual_scale: 5.0
  learning_rate: 0.000775420926821536
  buffer_size: 300000
  batch_size: 1024
  gamma: 0.9998165900326094
  learning_starts: 2000
  train_freq: 6
  gradient_steps: 6
run:
  algo: td3
  residual: null
  seed: 105
  timesteps_requested: 50000
  timesteps: 20000
  n_envs: 1
  vec_env: native
  command: search-rl trial 5
