args:
  algo: ppo
  checkpoint_freq: 500000
  critic_warmup: 0
  dagger: 0
  env: hopper_env/Balance-v1
  eval_episodes: 64
  eval_freq: 500000
  hyperparams:
    env_kwargs:
      control_rate: 100
      mass_factor:
      - 0.8
      - 1.2
      mu:
      - 0.2
      - 0.8
    error_integral:
      bound: 1.0
      window: 0.1
    eval_env_kwargs:
      mass_factor:
      - 0.8
      - 1.2
      mu:
      - 0.2
      - 0.8
  n_envs: null
  progress_bar: false
  residual: 0.0
  residual_base: paper
  residual_gate: 0.0
  residual_hold: 1
  resume: null
  run_dir: runs
  run_name: Balance-v1_ppo_integral_0
  seed: 0
  threads: 2
  total_timesteps: null
hyperparams:
  batch_size: 2048
  clip_range: 0.2
  dagger:
    batch: 1024
    epochs: 30
    lr: 0.001
    steps: 1250
  ent_coef: 0.0
  env_kwargs:
    control_rate: 100
    mass_factor:
    - 0.8
    - 1.2
    mu:
    - 0.2
    - 0.8
  error_integral:
    bound: 1.0
    window: 0.2
  eval_env_kwargs:
    mass_factor:
    - 0.8
    - 1.2
    mu:
    - 0.2
    - 0.8
  gae_lambda: 0.98
  gamma: 0.995
  learning_rate: 0.0003
  mass_adapt: {}
  n_envs: 64
  n_epochs: 5
  n_steps: 128
  normalize: true
  obs_filter:
    time_constant: 0.01
  policy: MlpPolicy
  policy_kwargs: dict(net_arch=dict(pi=[], vf=[128, 128]), log_std_init=-1.5)
  total_timesteps: 12000000
robust_search:
  base: training/models/Balance-v1_ars_blend_0
  blend_analytic: 0.0
  checkpoint_every: 5
  delta_std: 0.03
  episodes: 8
  fit_episodes: 64
  integral_window: 0.2
  learning_rate: 0.01
  mass_adapt: true
  n_delta: 8
  n_top: 4
  obs_filter: 0.01
  run_dir: runs
  run_name: Balance-v1_ars_mass_2
  seed: 2
  threads: 2
  updates: 20
