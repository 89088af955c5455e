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
    - 64
    - 64
    log_std_init: -1.0
    activation_fn: relu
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
  n_steps: 512
  batch_size: 32
  n_epochs: 1
  gamma: 0.9976735796248747
  gae_lambda: 0.9465327103769479
  learning_rate: 0.00021136020972303512
  ent_coef: 9.650641106867163e-06
  clip_range: 0.2
  max_grad_norm: 1.2330206639534
run:
  algo: ppo
  residual: null
  seed: 107
  timesteps_requested: 500000
  timesteps: 200000
  n_envs: 8
  vec_env: native
  command: search-rl trial 7
