# Diagnosis D: the shipped TD3 file (with its corrected noise, 0.1) and SB3's reward
# normalisation (VecNormalize, rewards divided by a running return std and clipped at 10, as
# PPO's file has it): the divergence penalty's -1e6 training reward then weighs no more than
# any other clipped step. Everything else as agents/hyperparams/td3.yml.
# TD3 on fohflc_gym/TwoLinkArm-v0: an RL Baselines3 Zoo file, run unchanged by the Zoo and by
# `fohflc train-rl` (the forms of the project's settings: agents/rl/config.py, docs/rl.md):
#   python -m rl_zoo3.train --algo td3 --env fohflc_gym/TwoLinkArm-v0 \
#       --gym-packages fohflc_gym --conf-file agents/hyperparams/td3.yml
fohflc_gym/TwoLinkArm-v0: &direct
  n_timesteps: !!float 8e4
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: false, norm_reward: true}
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  # training rewards x100 (the episode return reported stays -COF)
  vec_env_wrapper:
    - agents.rl.vec_env.RewardScale: {scale: 100.0}
  noise_type: normal
  # SB3 adds the noise to the action scaled to [-1, 1]: 0.1 is 2 N m of the 20 N m bound
  # (until 2026-12-24 this file said 2.0, read as N m but applied as 40 N m)
  noise_std: 0.1
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  # asinh(obs / scale) inside the policy; scales per entry as in sac.yml
  policy_kwargs: >-
    dict(net_arch=[64, 64],
    features_extractor_class=get_class_by_name("agents.rl.features.AsinhObs"),
    features_extractor_kwargs=dict(scale=[0.01, 0.01, 0.1, 0.1,
    1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]))

# Residual TD3 (see sac.yml); the Zoo needs --gym-packages agents.rl.zoo for this env id.
fohflc_agents/ResidualTwoLinkArm-v0:
  <<: *direct
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0, base: fohflc,
               residual_scale: 5.0}
  noise_std: 0.1            # 0.5 N m: 0.1 of the 5 N m correction bound
