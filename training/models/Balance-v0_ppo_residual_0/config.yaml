args:
  algo: ppo
  checkpoint_freq: 500000
  dagger: 0
  env: hopper_env/Balance-v0
  eval_episodes: 64
  eval_freq: 250000
  hyperparams:
    clip_range: 0.1
    learning_rate: 0.0001
    policy_kwargs: dict(net_arch=[128, 128], log_std_init=-3.0)
  n_envs: null
  progress_bar: false
  residual: 0.1
  resume: null
  run_dir: runs
  run_name: null
  seed: 0
  threads: 2
  total_timesteps: 1000000
hyperparams:
  batch_size: 4096
  clip_range: 0.1
  dagger:
    batch: 1024
    epochs: 30
    lr: 0.001
    steps: 1250
  ent_coef: 0.0
  env_kwargs: {}
  gae_lambda: 0.98
  gamma: 0.998
  learning_rate: 0.0001
  n_envs: 64
  n_epochs: 10
  n_steps: 128
  normalize: true
  policy: MlpPolicy
  policy_kwargs: dict(net_arch=[128, 128], log_std_init=-3.0)
  total_timesteps: 1000000
