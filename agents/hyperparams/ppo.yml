# PPO on fohflc_gym/TwoLinkArm-v0: an RL Baselines3 Zoo file, run unchanged by the Zoo and by
# `fohflc train-rl` (the forms of the project's settings: agents/rl/config.py, docs/rl.md):
#   python -m rl_zoo3.train --algo ppo --env fohflc_gym/TwoLinkArm-v0 \
#       --gym-packages fohflc_gym --conf-file agents/hyperparams/ppo.yml
# 8 arms, 512 steps each per rollout (about one 400-step episode).
fohflc_gym/TwoLinkArm-v0: &direct
  n_timesteps: !!float 4e6
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: false, norm_reward: true}
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  # training rewards x100 (the episode return reported stays -COF)
  vec_env_wrapper:
    - agents.rl.vec_env.RewardScale: {scale: 100.0}
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  # asinh(obs / scale) inside the policy; scales per entry as in sac.yml
  policy_kwargs: >-
    dict(net_arch=[64, 64], log_std_init=-1.0,
    features_extractor_class=get_class_by_name("agents.rl.features.AsinhObs"),
    features_extractor_kwargs=dict(scale=[0.01, 0.01, 0.1, 0.1,
    1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]))

# Residual PPO (see sac.yml); the Zoo needs --gym-packages agents.rl.zoo for this env id.
fohflc_agents/ResidualTwoLinkArm-v0:
  <<: *direct
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0, base: fohflc,
               residual_scale: 5.0}
