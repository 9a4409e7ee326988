# PPO hyperparameters keyed by env id (rl-baselines3-zoo style); `default` is merged under each.
default:
  n_envs: 64
  policy: MlpPolicy
  n_steps: 128
  batch_size: 4096
  n_epochs: 10
  # At 250 Hz a fall develops over ~250 steps: a short horizon (gamma 0.99, ~100
  # steps) did not learn to balance in 1.5 M steps (documented in the README).
  gamma: 0.998
  gae_lambda: 0.98
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"
  normalize: true
  env_kwargs: {}
  # --dagger N: warm start from the analytic controller (training/imitate.py). One
  # iteration = `steps` steps of every env, labelled by the controller.
  dagger: {steps: 1250, epochs: 30, batch: 1024, lr: 1.0e-3}

hopper_env/Balance-v0:
  total_timesteps: 5000000

hopper_env/Hop-v0:
  total_timesteps: 3000000
