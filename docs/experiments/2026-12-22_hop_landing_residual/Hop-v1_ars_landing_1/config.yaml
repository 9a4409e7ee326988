args:
  algo: ppo
  env: hopper_env/Hop-v1
  residual: 0.1
  residual_base: robust
  residual_gate: 0.3
  residual_hold: 1
  residual_phase: true
  seed: 1
hop_search:
  checkpoint_every: 4
  delta_std: 0.05
  gate: 0.3
  learning_rate: 0.02
  lengths:
  - 0.3
  - 0.31
  - 0.32
  - 0.33
  - 0.34
  - 0.35
  - 0.36
  - 0.37
  - 0.38
  - 0.39
  - 0.4
  - 0.41
  - 0.42
  - 0.43
  - 0.44
  - 0.45
  - 0.46
  - 0.47
  - 0.48
  - 0.49
  - 0.5
  - 0.51
  - 0.52
  - 0.53
  - 0.54
  - 0.55
  - 0.56
  - 0.57
  - 0.58
  - 0.59
  - 0.6
  - 0.61
  - 0.62
  - 0.63
  - 0.64
  - 0.65
  - 0.66
  - 0.67
  - 0.68
  - 0.69
  - 0.7
  n_delta: 8
  n_top: 4
  phases:
  - landing
  run_dir: runs
  run_name: Hop-v1_ars_landing_1
  scale: 0.1
  seed: 1
  threads: 2
  updates: 16
hyperparams:
  normalize: false
  policy_kwargs:
    net_arch:
      pi: []
      vf:
      - 64
      - 64
