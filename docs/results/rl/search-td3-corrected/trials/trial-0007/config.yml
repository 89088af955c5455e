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
  noise_std: 0.8550950337517157
  residual_scale: 5.0
  learning_rate: 2.332691667598768e-05
  buffer_size: 300000
  batch_size: 1024
  gamma: 0.9998838326775196
  learning_starts: 2000
  train_freq: 7
  gradient_steps: 7
run:
  algo: td3
  residual: null
  seed: 107
  timesteps_requested: 50000
  timesteps: 25000
  n_envs: 1
  vec_env: native
  command: search-rl trial 7
