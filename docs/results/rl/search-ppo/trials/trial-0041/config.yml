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
  n_steps: 512
  batch_size: 64
  n_epochs: 20
  gamma: 0.9746063535259497
  gae_lambda: 0.9994376943749632
  learning_rate: 0.00010344919557082915
  ent_coef: 0.05808356949253644
  clip_range: 0.4
  max_grad_norm: 1.2255085383979991
run:
  algo: ppo
  residual: null
  seed: 141
  timesteps_requested: 500000
  timesteps: 503808
  n_envs: 8
  vec_env: native
  command: search-rl trial 41
