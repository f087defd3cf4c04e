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
    return {"state_std": float(rand.mean(0).std()), "action_std": float(rand.std(0).mean()),
            "advice": algo.advice(), "action_gap": algo.action_gap()}


def load(run: Path):
    """The trainer of a finished AILO run folder, from its config and its checkpoint."""
    from ailo.errors import AiloError
    from ailo.stages.common import load_run

    trainer = load_run(run)
    if trainer.cfg.algo != "ailo":
        trainer.close()
        raise AiloError(f"{run} is a run of {trainer.cfg.algo!r}: pass runs of ailo")
    return trainer


def load_or_exit(ap: argparse.ArgumentParser, run: Path):
    """:func:`load`, or the usage error (one line, exit 2) that says why it cannot."""
    from ailo.errors import AiloError

    try:
        return load(run)
    except AiloError as e:
        ap.error(str(e))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="AILO run folders with their checkpoint/")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    lines = ["| run | state std | action std | advice | action gap |", "|---|---|---|---|---|"]
    for run in args.runs:
        trainer = load_or_exit(ap, run)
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
