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
  n_steps: 32
  batch_size: 512
  n_epochs: 10
  gamma: 0.9961526476377193
  gae_lambda: 0.9997308094175074
  learning_rate: 0.0014918031302694817
  ent_coef: 4.4971590998794574e-05
  clip_range: 0.3
  max_grad_norm: 1.3487877946870868
run:
  algo: ppo
  residual: null
  seed: 101
  timesteps_requested: 500000
  timesteps: 500224
  n_envs: 8
  vec_env: native
  command: search-rl trial 1
