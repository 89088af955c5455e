fohflc_gym/TwoLinkArm-v0:
  n_timesteps: 80000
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
  noise_type: normal
  noise_std: 0.6169339968747569
  residual_scale: 5.0
  learning_rate: 1.3758801868940925e-05
  buffer_size: 300000
  batch_size: 512
  gamma: 0.9987905688731574
  learning_starts: 2000
  train_freq: 6
  gradient_steps: 6
run:
  algo: td3
  residual: null
  seed: 1
  timesteps_requested: 50000
  timesteps: 50004
  n_envs: 1
  vec_env: native
  command: fohflc train-rl --algo td3 --hyperparams docs/results/rl/search-td3-corrected/best.yml
    --profile industrial --seed 1 --timesteps 50000 --eval-freq 5000 --checkpoint-freq
    50000 --validation heldout-noise --no-tensorboard --quiet --out docs/results/rl/search-td3-corrected/fresh/seed1
