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
  n_steps: 4096
  batch_size: 256
  n_epochs: 1
  gamma: 0.9992196613969964
  gae_lambda: 0.9919516768550694
  learning_rate: 0.00039545449152182183
  ent_coef: 0.024552318904719553
  clip_range: 0.2
  max_grad_norm: 0.40166722370187613
run:
  algo: ppo
  residual: null
  seed: 110
  timesteps_requested: 500000
  timesteps: 200000
  n_envs: 8
  vec_env: native
  command: search-rl trial 10
