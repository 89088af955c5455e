# PPO on fohflc_gym/TwoLinkArm-v0, RL Baselines3 Zoo style (see agents/rl/config.py).
# 8 arms in the native vector env, 512 steps each per rollout (about one 400-step episode).
fohflc_gym/TwoLinkArm-v0:
  n_timesteps: !!float 4e6
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: false, norm_reward: true}
  obs_asinh_scale:          # the agent sees asinh(obs / scale), per observation group
    {e: 0.01, de: 0.1, q: 1.0, dq: 1.0, q_ref: 1.0, dq_ref: 1.0, ddq_ref: 1.0, t: 1.0}
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  reward_scale: 100.0
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}

fohflc_gym/TwoLinkArm-v0/residual:
  residual_scale: 5.0
