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

# Pure RL on Balance-v1 (no demonstrations, no controller in the loop or the action).
# Its goal-relative observation makes eq (13)'s law a linear function of the observation
# (python -m training.probe_balance: a least-squares fit of the analytic controller's
# torques on it is right to 0.8 N m rms and recovers 97 %), so the actor is linear; the
# critic keeps its hidden layers. Trained at 100 Hz, evaluated at the task's 250 Hz (a
# state-feedback law does not depend on the rate): at 250 Hz with gamma 0.998 the same
# agent stayed at 0-2 % recovered to 6 M steps; at 100 Hz, gamma 0.995 (the same 2 s
# horizon, the recovery's time scale, in fewer decisions) it reached 89 % by 8 M.
# README, "Training".
hopper_env/Balance-v1:
  total_timesteps: 12000000
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.995
  policy_kwargs: "dict(net_arch=dict(pi=[], vf=[128, 128]), log_std_init=-1.5)"
  env_kwargs: {control_rate: 100}
  eval_env_kwargs: {}  # validation at the task's own 250 Hz

# Hop-v1 (`make train-hop-dagger-v1`): DAgger from the analytic controller with the time
# observation, DART noise on the expert's actions and half the envs following it, fits
# by a fixed number of minibatch steps (a precise fit needs steps, not passes); then
# PPO. README, "Training": the student landed 1 of 64 validation hops (not shipped).
hopper_env/Hop-v1:
  # 400 envs: each DAgger iteration labels 800 k states (the 0.7 m hop first landed
  # with 10x the data of a 40-env rollout).
  n_envs: 400
  total_timesteps: 1000000
  learning_rate: 1.0e-5
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256, 256], vf=[256, 256]), activation_fn=nn.SiLU, log_std_init=-4.0)"
  dagger: {steps: 2000, batch: 1024, lr: 1.0e-3, epochs: 1, noise: [0.0, 0.03, 0.06, 0.1], mix: 0.5, first_updates: 30000, updates: 10000}
