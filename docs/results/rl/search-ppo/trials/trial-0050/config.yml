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
  n_steps: 256
  batch_size: 32
  n_epochs: 20
  gamma: 0.9751343768427502
  gae_lambda: 0.9997620290026046
  learning_rate: 4.9237640250503916e-05
  ent_coef: 0.055520151824537754
  clip_range: 0.4
  max_grad_norm: 1.1519563023369062
run:
  algo: ppo
  residual: null
  seed: 150
  timesteps_requested: 500000
  timesteps: 501760
  n_envs: 8
  vec_env: native
  command: search-rl trial 50
