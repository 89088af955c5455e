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
  batch_size: 256
  n_epochs: 1
  gamma: 0.9945818651800783
  gae_lambda: 0.9694610337013244
  learning_rate: 0.0004771587389216565
  ent_coef: 0.005306150658501792
  clip_range: 0.2
  max_grad_norm: 1.7518458299609734
run:
  algo: ppo
  residual: null
  seed: 123
  timesteps_requested: 500000
  timesteps: 250000
  n_envs: 8
  vec_env: native
  command: search-rl trial 23
