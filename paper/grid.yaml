# The paper's grid for `ailo sweep paper/grid.yaml --address auto` (paths relative to this file).
# Each task's demonstrations and RED come first (dvc repro paper/dvc.yaml -s demos, or the commands
# in docs/cluster.md); the run folders are those of the DVC pipeline, so either can continue the other.
runs: ../data/paper/runs
steps: 1000000
eval_every: 20
tasks:
  hopper: {demos: ../data/paper/hopper/demos.h5, red: ../data/paper/hopper/red}
  halfcheetah: {demos: ../data/paper/halfcheetah/demos.h5, red: ../data/paper/halfcheetah/red}
  walker: {demos: ../data/paper/walker/demos.h5, red: ../data/paper/walker/red}
  ant: {demos: ../data/paper/ant/demos.h5, red: ../data/paper/ant/red}
  humanoid: {demos: ../data/paper/humanoid/demos.h5, red: ../data/paper/humanoid/red}
mismatches: [heavy, drag, light]
algos: [gaifo, vail, i2l, bco, ailo, rl]
seeds: [0, 1, 2, 3, 4, 5]
cpus_per_run: 1
