# SAC hyperparameters keyed by env id (rl-baselines3-zoo style); `default` is merged under each.
default:
  n_envs: 4
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  train_freq: 1
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  policy_kwargs: "dict(net_arch=[256, 256])"
  normalize: false
  env_kwargs: {}

hopper_env/Balance-v0:
  total_timesteps: 500000

hopper_env/Hop-v0:
  total_timesteps: 500000
  gamma: 0.995
