fohflc_gym/TwoLinkArm-v0: &id001
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 1
  normalize: false
  env_kwargs:
    scenario: nominal
    control_dt: 0.01
    torque_limit: 20.0
  policy_kwargs:
    net_arch:
    - 256
    - 256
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
  learning_rate: 1.456988422123591e-05
  buffer_size: 300000
  batch_size: 2048
  gamma: 0.9974466211548487
  tau: 0.001464923337799384
  learning_starts: 2000
  train_freq: 10
  gradient_steps: 10
  ent_coef: auto
fohflc_agents/ResidualTwoLinkArm-v0: *id001
