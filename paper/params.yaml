# The AILO paper's grid: 5 tasks x heavy/drag/light x 6 algorithms x 6 seeds (540 runs of 1M steps),
# and its Fig. 4 ablation on Walker (mass and friction ratios from 1 upward, AILO vs GAIfO).
#   dvc repro paper/dvc.yaml                  # everything, one stage at a time
#   dvc exp run paper/dvc.yaml --queue ...    # or queued experiments in parallel (docs/pipeline.md)
#   ailo sweep paper/grid.yaml --address ...  # or the runs on a Ray cluster (docs/cluster.md)
# Expert settings: those of results/expert_<task>/ (its COMMAND.md has the measured returns).
workers: 1
experts:   # the settings of results/expert_<task>/ (minibatch 64, 10 epochs, lr 3e-4 annealed)
  - {task: hopper, steps: 1000000, n_envs: 1, n_steps: 2048, eval_every: 10, target_kl: none, transitions: 50}
  - {task: halfcheetah, steps: 3000000, n_envs: 1, n_steps: 2048, eval_every: 20, target_kl: none, transitions: 50}
  - {task: walker, steps: 1500000, n_envs: 1, n_steps: 2048, eval_every: 20, target_kl: none, transitions: 50}
  - {task: ant, steps: 3000000, n_envs: 1, n_steps: 2048, eval_every: 20, target_kl: 0.02, transitions: 50}
  - {task: humanoid, steps: 3000000, n_envs: 1, n_steps: 2048, eval_every: 20, target_kl: 0.02, transitions: 1000}   # the Ant settings: 7,393 in one attempt (results/expert_humanoid)
mismatches: [heavy, drag, light]
algos: [gaifo, vail, i2l, bco, ailo, rl]
seeds: [0, 1, 2, 3, 4, 5]
steps: 1000000
eval_every: 20
ablation:
  task: walker
  mismatches: ["heavy:1", "heavy:1.5", "heavy:2", "heavy:3", "drag:1", "drag:1.5", "drag:2", "drag:3"]
  algos: [ailo, gaifo]
  seeds: [0, 1]
