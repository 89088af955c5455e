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
  n_steps: 512
  batch_size: 128
  n_epochs: 20
  gamma: 0.9791678750547675
  gae_lambda: 0.9998489726219102
  learning_rate: 2.2411510195403224e-05
  ent_coef: 0.037798034558766146
  clip_range: 0.4
  max_grad_norm: 1.9656895687765878
run:
  algo: ppo
  residual: null
  seed: 151
  timesteps_requested: 500000
  timesteps: 200000
  n_envs: 8
  vec_env: native
  command: search-rl trial 51
