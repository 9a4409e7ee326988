# PPO hyperparameters keyed by env id (rl-baselines3-zoo style); `default` is merged under each.
default:
  n_envs: 16
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"
  normalize: true
  env_kwargs: {}

hopper_env/Balance-v0:
  total_timesteps: 3000000

hopper_env/Hop-v0:
  total_timesteps: 3000000
  gamma: 0.995
