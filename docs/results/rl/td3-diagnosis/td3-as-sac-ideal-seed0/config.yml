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
  noise_std: 0.1
  residual_scale: 5.0
  learning_rate: 0.00073
  tau: 0.02
  policy_delay: 1
  target_policy_noise: 0.0
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
run:
  algo: td3
  residual: null
  seed: 0
  timesteps_requested: 80000
  timesteps: 80000
  n_envs: 1
  vec_env: native
  command: fohflc train-rl --algo td3 --hyperparams docs/results/rl/td3-diagnosis/td3-as-sac.yml
    --seed 0 --timesteps 80000 --eval-freq 5000 --checkpoint-freq 40000 --no-tensorboard
    --quiet --out docs/results/rl/td3-diagnosis/td3-as-sac-ideal-seed0
