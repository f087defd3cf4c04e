# The paper's grid (paper/params.yaml): one expert, demonstration file and RED per task, then every
# (task, mismatch, algorithm, seed) run and the Walker ablation, then one report per task.
stages:
  expert:
    matrix:
      x: ${experts}
    wdir: ..
    cmd: >-
      ailo train-expert --task ${item.x.task} --out data/paper/${item.x.task}/expert --steps ${item.x.steps}
      --n-envs ${item.x.n_envs} --n-steps ${item.x.n_steps} --minibatch 64 --epochs 10 --lr 0.0003 --eval-every ${item.x.eval_every}
      --eval-episodes 5 --ppo env-workers=${workers} --ppo target-kl=${item.x.target_kl} --no-progress --force
    deps:
      - ailo
      - stages/train_expert.py
      - stages/common.py
    params:
      - workers
    outs:
      - data/paper/${item.x.task}/expert

  demos:
    matrix:
      x: ${experts}
    wdir: ..
    cmd: >-
      ailo collect-expert --expert data/paper/${item.x.task}/expert/best_policy --out data/paper/${item.x.task}/demos.h5
      --transitions ${item.x.transitions} --rollouts 10 --seed 0 --force &&
      ailo pretrain-red --demos data/paper/${item.x.task}/demos.h5 --out data/paper/${item.x.task}/red --force
    deps:
      - ailo
      - stages/collect_expert.py
      - stages/pretrain_red.py
      - data/paper/${item.x.task}/expert
    outs:
      - data/paper/${item.x.task}/demos.h5
      - data/paper/${item.x.task}/red

  train:
    matrix:
      x: ${experts}
      mismatch: ${mismatches}
      algo: ${algos}
      seed: ${seeds}
    wdir: ..
    cmd: >-
      ailo train --algo ${item.algo} --task ${item.x.task} --mismatch ${item.mismatch} --seed ${item.seed}
      --demos data/paper/${item.x.task}/demos.h5 --red data/paper/${item.x.task}/red
      --out data/paper/runs/${item.x.task}/${item.algo}-${item.mismatch}-s${item.seed} --steps ${steps}
      --eval-every ${eval_every} --ppo env-workers=${workers} --no-progress --force
    deps:
      - ailo
      - stages/train.py
      - stages/common.py
      - data/paper/${item.x.task}/demos.h5
      - data/paper/${item.x.task}/red
    params:
      - steps
      - eval_every
      - workers
    outs:
      - data/paper/runs/${item.x.task}/${item.algo}-${item.mismatch}-s${item.seed}

  ablation:
    matrix:
      mismatch: ${ablation.mismatches}
      algo: ${ablation.algos}
      seed: ${ablation.seeds}
    wdir: ..
    cmd: >-
      ailo train --algo ${item.algo} --task ${ablation.task} --mismatch ${item.mismatch} --seed ${item.seed}
      --demos data/paper/${ablation.task}/demos.h5 --red data/paper/${ablation.task}/red
      --out data/paper/ablation/${item.algo}-${item.mismatch}-s${item.seed} --steps ${steps}
      --eval-every ${eval_every} --ppo env-workers=${workers} --no-progress --force
    deps:
      - ailo
      - stages/train.py
      - stages/common.py
      - data/paper/walker/demos.h5
      - data/paper/walker/red
    params:
      - steps
      - eval_every
      - workers
    outs:
      - data/paper/ablation/${item.algo}-${item.mismatch}-s${item.seed}

  report:
    matrix:
      x: ${experts}
    wdir: ..
    cmd: >-
      ailo report data/paper/runs/${item.x.task} --out data/paper/report/${item.x.task}
      --title "${item.x.task}: the paper's grid" --force
    deps:
      - ailo
      - stages/report.py
      - data/paper/runs/${item.x.task}
    outs:
      - data/paper/report/${item.x.task}:
          cache: false
