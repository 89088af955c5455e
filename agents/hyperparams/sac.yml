# SAC on fohflc_gym/TwoLinkArm-v0, RL Baselines3 Zoo style (see agents/rl/config.py for the keys
# that differ from the Zoo: policy_kwargs/normalize are YAML mappings, reward_scale,
# residual_scale, obs_asinh_scale).
# The env steps at control_dt = 10 ms (400 steps per 4 s episode); the physics still integrates
# at sim_dt = 1e-4 s. Why 10 ms: see docs/rl.md ("Choice of control_dt").
fohflc_gym/TwoLinkArm-v0:
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  obs_asinh_scale:          # the agent sees asinh(obs / scale), per observation group
    {e: 0.01, de: 0.1, q: 1.0, dq: 1.0, q_ref: 1.0, dq_ref: 1.0, ddq_ref: 1.0, t: 1.0}
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  reward_scale: 100.0
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: {net_arch: [64, 64]}

# Merged over the section above by `fohflc train-rl --residual KIND`.
fohflc_gym/TwoLinkArm-v0/residual:
  residual_scale: 5.0
