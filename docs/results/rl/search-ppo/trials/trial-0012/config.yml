fohflc_gym/TwoLinkArm-v0:
  n_timesteps: 4000000
  policy: MlpPolicy
  n_envs: 8
  normalize:
    norm_obs: false
    norm_reward: true
  env_kwargs:
    scenario: nominal
    control_dt: 0.01
    torque_limit: 20.0
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -1.0
    activation_fn: tanh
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
  n_steps: 1024
  batch_size: 1024
  n_epochs: 20
  gamma: 0.9981851036787928
  gae_lambda: 0.9992961213028283
  learning_rate: 0.00010761486077272132
  ent_coef: 4.7026035360893443e-08
  clip_range: 0.4
  max_grad_norm: 1.4034217778922056
run:
  algo: ppo
  residual: null
  seed: 112
  timesteps_requested: 500000
  timesteps: 200000
  n_envs: 8
  vec_env: native
  command: search-rl trial 12
