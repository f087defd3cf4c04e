# Default parameters of the DVC pipeline: a small built-in run (minutes on 2 cores).
# The benchmarks under bench/ use larger budgets; see results/.
seed: 0
task: hopper

expert:
  steps: 150000          # env steps of MaxEnt PPO on the true reward (the benchmark expert used 900k)
  n_envs: 4
  n_steps: 512
  minibatch: 64
  epochs: 10
  lr: 0.0003
  eval_every: 10

collect:
  transitions: 50        # paper A.2: 50 expert transitions (1000 for Humanoid)
  rollouts: 10

red:
  epochs: 3000
  ensemble: 5

train:
  algos: [ailo]
  mismatches: [heavy]
  steps: 50000
  n_envs: 4
  n_steps: 512
  minibatch: 64
  epochs: 10
  lr: 0.0003
  init_alpha: 0.001      # small, fast-adapting entropy coefficient (the defaults; results/superseded/hopper_v1: why)
  alpha_lr: 0.01
  advisor_lr: 0.001
  lr_anneal: true        # PPO's lr decays linearly to 0 over the run ...
  normalize_reward: true # ... its reward is scaled by the running return std ...
  models_lr_anneal: true # ... and so do the lrs of AILO's f_omega, D' and advisor (results/hopper_anneal)
  eval_every: 5
