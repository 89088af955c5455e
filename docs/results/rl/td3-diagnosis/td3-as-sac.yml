# Diagnosis F: TD3 made as close to SAC without its entropy term (sac-no-entropy.yml) as TD3
# allows: SAC's learning rate and target rate, no target-policy smoothing and no delayed actor
# updates. What still differs from that SAC run is the actor: deterministic with fixed additive
# exploration noise (0.1 of the bound), against SAC's Gaussian with a learned spread.
# Everything else as agents/hyperparams/td3.yml (td3-diagnosis/README.md, third round).
fohflc_gym/TwoLinkArm-v0: &direct
  n_timesteps: !!float 8e4
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  # training rewards x100 (the episode return reported stays -COF)
  vec_env_wrapper:
    - agents.rl.vec_env.RewardScale: {scale: 100.0}
  noise_type: normal
  # SB3 adds the noise to the action scaled to [-1, 1]: 0.1 is 2 N m of the 20 N m bound
  # (until 2026-12-24 this file said 2.0, read as N m but applied as 40 N m)
  noise_std: 0.1
  learning_rate: !!float 7.3e-4   # was 1e-3 (SAC's value)
  tau: 0.02                       # SB3's TD3 default 0.005 (SAC's value)
  policy_delay: 1                 # was TD3's 2: the actor updated every step
  target_policy_noise: 0.0        # was TD3's 0.2: no target smoothing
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
