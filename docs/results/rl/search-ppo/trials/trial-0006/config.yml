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
  n_steps: 128
  batch_size: 64
  n_epochs: 1
  gamma: 0.9987986797496237
  gae_lambda: 0.999001144418323
  learning_rate: 0.0017237171486313423
  ent_coef: 9.574449961149082e-08
  clip_range: 0.1
  max_grad_norm: 1.0364008752283849
run:
  algo: ppo
  residual: null
  seed: 106
  timesteps_requested: 500000
  timesteps: 200000
  n_envs: 8
  vec_env: native
  command: search-rl trial 6
