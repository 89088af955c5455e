# Diagnosis E: SAC with its entropy term switched off (ent_coef fixed at 0 instead of
# "auto"); everything else as agents/hyperparams/sac.yml. With no entropy bonus SAC's
# squashed-Gaussian actor is charged nothing for pushing its tanh to the ends, like TD3's
# deterministic actor; this tests whether the entropy term is what keeps SAC off the
# torque bound (td3-diagnosis/README.md, third round).
fohflc_gym/TwoLinkArm-v0: &direct
  n_timesteps: !!float 2e5
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
  # training rewards x100 (the episode return reported stays -COF)
  vec_env_wrapper:
    - agents.rl.vec_env.RewardScale: {scale: 100.0}
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  # was: auto (the learned temperature)
  ent_coef: 0.0
  # The agent sees asinh(obs / scale), the map inside the policy (its features extractor).
  # One scale per observation entry: e1 e2 [rad], de1 de2 [rad/s], q, dq, q_ref, dq_ref,
  # ddq_ref (2 each), t. The Zoo evaluates this string; fohflc train-rl reads it as data.
  policy_kwargs: >-
    dict(net_arch=[64, 64],
    features_extractor_class=get_class_by_name("agents.rl.features.AsinhObs"),
    features_extractor_kwargs=dict(scale=[0.01, 0.01, 0.1, 0.1,
    1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]))
