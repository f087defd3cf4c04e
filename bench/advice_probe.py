"""How much AILO's reward net f_omega reads the action, from finished runs' checkpoints.

For each run folder (written by `ailo train --algo ailo` or bench/benchmark.py, with its
``checkpoint/``), at the demonstrations' expert states ``s_e``:

- ``state std``: the std over the expert states of f_omega's logit, averaged over random actions;
- ``action std``: the std over uniformly random actions at a fixed expert state, averaged over states;
- ``advice``: f_omega at the advisor's mean action minus at the learner's, averaged over states
  (what the curve column ``f_advice`` logs during training);
- ``action gap``: the mean distance between the advisor's and the learner's mean actions.

An f_omega with ``action std`` near 0 scores pairs by their state alone: the learner's reward then
carries none of the advisor's advice. Usage:

    python bench/advice_probe.py runs/x/ailo-heavy-s3 runs/y/ailo-heavy-s3 ...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def probe(trainer, samples: int = 32, seed: int = 0) -> dict:
    """The four measures above for a trainer of AILO (loaded or in memory)."""
    algo = trainer.algo
    s = algo.expert_s
    low, high = trainer.vec.action_space.low, trainer.vec.action_space.high
    rng = np.random.default_rng(seed)
    rand = np.stack([algo.f.logits(s, rng.uniform(low, high, size=(len(s), len(low)))) for _ in range(samples)])
    advisor = algo.advisor.applied_np(algo.advisor.act_np(algo.norm.normalize(s), None)[0])
    learner = np.asarray(trainer.ppo.mean_action(s))
    return {"state_std": float(rand.mean(0).std()), "action_std": float(rand.std(0).mean()),
            "advice": float(np.mean(algo.f.logits(s, advisor) - algo.f.logits(s, learner))),
            "action_gap": float(np.linalg.norm(advisor - learner, axis=-1).mean())}


def load(run: Path):
    """The trainer of a finished run folder, from its config and its checkpoint."""
    from ailo.demos import load_demos
    from ailo.errors import AiloError
    from ailo.red import load_red
    from ailo.trainer import TrainConfig, Trainer

    try:
        c = json.loads((run / "config.json").read_text())
        cfg = TrainConfig.from_dict({**c["train"], "algo_params": c["algo_params"]})
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise AiloError(f"{run}/config.json is missing or not a run's ({str(e).splitlines()[0][:60]}): pass a "
                        f"run folder written by `ailo train`") from None
    if cfg.algo != "ailo":
        raise AiloError(f"{run} is a run of {cfg.algo!r}: pass runs of ailo")
    trainer = Trainer(cfg, demos=load_demos(c["demos"], task=cfg.task), red=load_red(c["red"]))
    if not trainer.resume(run / "checkpoint"):
        trainer.close()
        raise AiloError(f"{run}/checkpoint holds no checkpoint: pass a finished run folder")
    return trainer


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="AILO run folders with their checkpoint/")
    args = ap.parse_args(argv)
    import torch

    from ailo.errors import AiloError

    torch.set_num_threads(1)
    lines = ["| run | state std | action std | advice | action gap |", "|---|---|---|---|---|"]
    for run in args.runs:
        try:
            trainer = load(run)
        except AiloError as e:
            ap.error(str(e))
        try:
            m = probe(trainer)
        finally:
            trainer.close()
        lines.append(f"| {run.parent.name}/{run.name} | {m['state_std']:.2f} | {m['action_std']:.2f} | "
                     f"{m['advice']:+.2f} | {m['action_gap']:.2f} |")
        print(lines[-1], file=sys.stderr, flush=True)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
