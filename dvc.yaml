# The pipeline: expert -> demonstrations -> RED -> one run per (algorithm, mismatch, seed) -> evaluation
# -> report. Every stage lists the code it runs and the params it reads, so a change to one of them
# reruns exactly the stages that depend on it. docs/pipeline.md explains each stage and its files.
stages:
  train_expert:
    cmd: >-
      ailo train-expert --task ${task} --out data/expert --steps ${expert.steps} --seed ${expert.seed}
      --n-envs ${expert.n_envs} --n-steps ${expert.n_steps} --minibatch ${expert.minibatch}
      --epochs ${expert.epochs} --lr ${expert.lr} --ppo env-workers=${workers} --eval-every ${expert.eval_every}
      --eval-episodes ${expert.eval_episodes} --no-progress --force
    deps:
      - ailo
      - stages/train_expert.py
      - stages/common.py
    params:
      - task
      - workers
      - expert
    outs:
      - data/expert/policy
      - data/expert/best_policy
      - data/expert/checkpoint
      - data/expert/config.json
    plots:
      - data/expert/curve.csv:
          x: env_steps
          y: eval_return
          cache: false

  expert_metrics:
    cmd: >-
      ailo evaluate --policy data/expert/best_policy --episodes 10 --seed ${collect.seed}
      --metrics data/metrics/expert.json --force
    deps:
      - ailo
      - stages/evaluate.py
      - stages/collect_expert.py
      - data/expert/best_policy
    params:
      - collect.seed
    metrics:
      - data/metrics/expert.json:
          cache: false

  collect_expert:
    cmd: >-
      ailo collect-expert --expert data/expert/best_policy --out data/demos.h5
      --transitions ${collect.transitions} --rollouts ${collect.rollouts} --seed ${collect.seed} --force
    deps:
      - ailo
      - stages/collect_expert.py
      - data/expert/best_policy
    params:
      - collect
    outs:
      - data/demos.h5

  pretrain_red:
    cmd: >-
      ailo pretrain-red --demos data/demos.h5 --out data/red --epochs ${red.epochs}
      --ensemble ${red.ensemble} --seed ${red.seed} --force
    deps:
      - ailo
      - stages/pretrain_red.py
      - data/demos.h5
    params:
      - red
    outs:
      - data/red

  train:
    matrix:
      algo: ${train.algos}
      mismatch: ${train.mismatches}
      seed: ${train.seeds}
    cmd: >-
      ailo train --algo ${item.algo} --task ${task} --mismatch ${item.mismatch} --seed ${item.seed}
      --demos data/demos.h5 --red data/red --out data/runs/${task}/${item.algo}-${item.mismatch}-s${item.seed}
      --steps ${train.steps} --ppo env-workers=${workers} --eval-every ${train.eval_every} --no-progress --force
    deps:
      - ailo
      - stages/train.py
      - stages/common.py
      - data/demos.h5
      - data/red
    params:
      - task
      - workers
      - train.steps
      - train.eval_every
    outs:
      - data/runs/${task}/${item.algo}-${item.mismatch}-s${item.seed}

  evaluate:
    matrix:
      algo: ${train.algos}
      mismatch: ${train.mismatches}
      seed: ${train.seeds}
    cmd: >-
      ailo evaluate --policy data/runs/${task}/${item.algo}-${item.mismatch}-s${item.seed}/policy
      --mismatch ${item.mismatch} --episodes ${evaluate.episodes} --seed ${item.seed} --demos data/demos.h5
      --metrics data/metrics/${item.algo}-${item.mismatch}-s${item.seed}.json --force
    deps:
      - ailo
      - stages/evaluate.py
      - stages/collect_expert.py
      - data/runs/${task}/${item.algo}-${item.mismatch}-s${item.seed}
      - data/demos.h5
    params:
      - task
      - evaluate
    metrics:
      - data/metrics/${item.algo}-${item.mismatch}-s${item.seed}.json:
          cache: false

  report:
    cmd: ailo report data/runs/${task} --out data/report --title "ailo pipeline (params.yaml)" --force
    deps:
      - ailo
      - stages/report.py
      - data/runs/${task}
    params:
      - task
    outs:
      - data/report/report.md:
          cache: false
      - data/report/table.csv:
          cache: false
      - data/report/runs.csv:
          cache: false
    plots:
      - data/report/curves:
          x: env_steps
          y: eval_normalized
          cache: false
