# The default pipeline (dvc repro): a Hopper expert, its 50 demonstration transitions, RED, then
# AILO and GAIfO on Hopper (heavy) with the library's recipe (docs/pipeline.md: wall time, what to
# expect). Every training setting not named here is the library default (ailo/ppo.py,
# ailo/algorithms/*), the one recipe the benchmarks in results/ use.
task: hopper
workers: 2               # env processes per run: both cores of a 2-core machine

expert:
  seed: 0
  steps: 1000000         # at 400k its 10 demonstration rollouts averaged 2,775 (some fell); 1M as results/expert_hopper
  n_envs: 1
  n_steps: 2048
  minibatch: 64
  epochs: 10
  lr: 0.0003
  eval_every: 10
  eval_episodes: 5

collect:
  transitions: 50        # the AILO paper's 50 expert transitions (1000 for Humanoid)
  rollouts: 10
  seed: 0

red:
  epochs: 3000
  ensemble: 5
  seed: 0

train:
  algos: [ailo, gaifo]
  mismatches: [heavy]
  seeds: [0]
  steps: 1000000
  eval_every: 20

evaluate:
  episodes: 10
