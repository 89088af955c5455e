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
  learning_rate: 3.080235117179432e-05
  buffer_size: 300000
  batch_size: 256
  gamma: 0.9984352442024681
  tau: 0.0011952921829116946
  learning_starts: 2000
  train_freq: 7
  gradient_steps: 7
  ent_coef: auto
run:
  algo: sac
  residual: fohflc
  seed: 3
  timesteps_requested: 50000
  timesteps: 50001
  n_envs: 1
  vec_env: native
  command: fohflc train-rl --algo sac --residual fohflc --residual-gains docs/results/rl/industrial/base-fohflc-industrial-0.01.json
    --hyperparams docs/results/rl/search-residual-sac-capped/best.yml --profile industrial
    --seed 3 --timesteps 50000 --eval-freq 5000 --checkpoint-freq 25000 --validation
    family-noise --no-tensorboard --quiet --out docs/results/rl/industrial-validated/residual-sac-searched-seed3
