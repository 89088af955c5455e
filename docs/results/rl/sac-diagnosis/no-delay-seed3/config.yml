fohflc_gym/TwoLinkArm-v0:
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
    - 64
    - 64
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
  learning_rate: 0.00073
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
run:
  algo: sac
  residual: null
  seed: 3
  timesteps_requested: 80000
  timesteps: 80000
  n_envs: 1
  vec_env: native
  command: fohflc train-rl --algo sac --timesteps 80000 --eval-freq 5000 --checkpoint-freq
    40000 --validation heldout-noise --no-tensorboard --quiet --seed 3 --profile industrial
    --delay 0 --out docs/results/rl/sac-diagnosis/no-delay-seed3
