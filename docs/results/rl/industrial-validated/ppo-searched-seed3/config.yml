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
    - 256
    - 256
    log_std_init: -1.0
    activation_fn: tanh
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
  batch_size: 64
  n_epochs: 20
  gamma: 0.9801914264714269
  gae_lambda: 0.9998291370238469
  learning_rate: 0.00011371245597698453
  ent_coef: 0.04513602114084028
  clip_range: 0.4
  max_grad_norm: 1.403567055410633
run:
  algo: ppo
  residual: null
  seed: 3
  timesteps_requested: 1000000
  timesteps: 1003520
  n_envs: 8
  vec_env: native
  command: fohflc train-rl --algo ppo --hyperparams docs/results/rl/search-ppo/best.yml
    --profile industrial --seed 3 --timesteps 1000000 --eval-freq 50000 --checkpoint-freq
    500000 --validation family-noise --no-tensorboard --quiet --out docs/results/rl/industrial-validated/ppo-searched-seed3
