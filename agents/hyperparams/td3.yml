# TD3 on fohflc_gym/TwoLinkArm-v0, RL Baselines3 Zoo style (see agents/rl/config.py).
fohflc_gym/TwoLinkArm-v0:
  n_timesteps: !!float 8e4
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  obs_asinh_scale:          # the agent sees asinh(obs / scale), per observation group
    {e: 0.01, de: 0.1, q: 1.0, dq: 1.0, q_ref: 1.0, dq_ref: 1.0, ddq_ref: 1.0, t: 1.0}
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  reward_scale: 100.0
  noise_type: normal
  noise_std: 0.1
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [64, 64]}

fohflc_gym/TwoLinkArm-v0/residual:
  residual_scale: 5.0
