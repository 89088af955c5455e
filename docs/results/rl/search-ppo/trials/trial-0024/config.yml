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
  n_steps: 256
  batch_size: 128
  n_epochs: 1
  gamma: 0.9970626876770109
  gae_lambda: 0.9992462561679436
  learning_rate: 0.00022169239773302686
  ent_coef: 0.0023848755725188126
  clip_range: 0.2
  max_grad_norm: 1.7005349403706502
run:
  algo: ppo
  residual: null
  seed: 124
  timesteps_requested: 500000
  timesteps: 200000
  n_envs: 8
  vec_env: native
  command: search-rl trial 24
