stages:
  train_expert:
    cmd: >-
      ailo train-expert --task ${task} --out data/expert --steps ${expert.steps} --seed ${seed}
      --n-envs ${expert.n_envs} --n-steps ${expert.n_steps} --minibatch ${expert.minibatch}
      --epochs ${expert.epochs} --lr ${expert.lr} --eval-every ${expert.eval_every} --no-progress
    deps:
      - stages/train_expert.py
      - stages/common.py
      - ailo
    params:
      - seed
      - task
      - expert
    outs:
      - data/expert/policy
      - data/expert/best_policy
      - data/expert/checkpoint
      - data/expert/config.json
    metrics:
      - data/expert/metrics.json:
          cache: false
    plots:
      - data/expert/curve.csv:
          x: env_steps
          y: eval_return
          cache: false

  collect_expert:
    cmd: >-
      ailo collect-expert --expert data/expert/best_policy --out data/demos.h5
      --transitions ${collect.transitions} --rollouts ${collect.rollouts} --seed ${seed}
    deps:
      - stages/collect_expert.py
      - data/expert/best_policy
      - ailo
    params:
      - seed
      - collect
    outs:
      - data/demos.h5

  pretrain_red:
    cmd: >-
      ailo pretrain-red --demos data/demos.h5 --out data/red --epochs ${red.epochs}
      --ensemble ${red.ensemble} --seed ${seed}
    deps:
      - stages/pretrain_red.py
      - data/demos.h5
      - ailo
    params:
      - seed
      - red
    outs:
      - data/red

  train:
    matrix:
      algo: ${train.algos}
      mismatch: ${train.mismatches}
    cmd: >-
      ailo train --algo ${item.algo} --task ${task} --mismatch ${item.mismatch} --demos data/demos.h5
      --red data/red --out data/runs/${item.algo}-${item.mismatch} --steps ${train.steps} --seed ${seed}
      --n-envs ${train.n_envs} --n-steps ${train.n_steps} --minibatch ${train.minibatch}
      --epochs ${train.epochs} --lr ${train.lr} --ppo init-alpha=${train.init_alpha}
      --ppo alpha-lr=${train.alpha_lr} --ppo lr-anneal=${train.lr_anneal}
      --ppo normalize-reward=${train.normalize_reward} --param ailo.advisor-lr=${train.advisor_lr}
      --param ailo.lr-anneal=${train.models_lr_anneal}
      --eval-every ${train.eval_every} --no-progress
    deps:
      - stages/train.py
      - stages/common.py
      - data/demos.h5
      - data/red
      - ailo
    params:
      - seed
      - task
      - train
    outs:
      - data/runs/${item.algo}-${item.mismatch}

  evaluate:
    matrix:
      algo: ${train.algos}
      mismatch: ${train.mismatches}
    cmd: >-
      ailo evaluate --policy data/runs/${item.algo}-${item.mismatch}/policy --mismatch ${item.mismatch}
      --episodes 10 --seed ${seed} --demos data/demos.h5 --out data/eval/${item.algo}-${item.mismatch}.json
    deps:
      - stages/evaluate.py
      - data/runs/${item.algo}-${item.mismatch}/policy
      - data/demos.h5
    params:
      - seed
    metrics:
      - data/eval/${item.algo}-${item.mismatch}.json:
          cache: false

  report:
    cmd: ailo report data/runs/* --out data/report --title "ailo pipeline (params.yaml)"
    deps:
      - stages/report.py
      - data/runs
    outs:
      - data/report
