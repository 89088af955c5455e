fohflc_gym/TwoLinkArm-v0:
  n_timesteps: 4000000
  policy: MlpPolicy
  n_envs: 8
  normalize:
    norm_obs: false
    norm_reward: true
  env_kwargs:
    scenario: nominal
    control_dt: 0.01
    torque_limit: 20.0
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -1.0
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
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
run:
  algo: ppo
  residual: null
  seed: 100
  timesteps_requested: 500000
  timesteps: 503808
  n_envs: 8
  vec_env: native
  command: fohflc train-rl --algo ppo --profile industrial --seed 100 --timesteps
    500000 --eval-freq 50000 --checkpoint-freq 500000 --validation family-noise --no-tensorboard
    --quiet --out docs/results/rl/search-ppo-reference/shipped-seed100
