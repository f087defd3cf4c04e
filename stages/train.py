"""Stage ``train``: one imitation (or oracle) run in the l-MDP with ``--algo``."""

from __future__ import annotations

from pathlib import Path

from ailo.algorithms import get_algorithm
from ailo.demos import read_demos
from ailo.red import load_red
from ailo.trainer import TrainConfig
from stages.common import ppo_config, run_training


def scoped_params(algo: str, params: dict | None) -> dict:
    """``KEY=VALUE`` applies to any algorithm; ``ALGO.KEY=VALUE`` only to ``ALGO`` (so one command
    line or pipeline can carry settings for several algorithms)."""
    out = {}
    for key, value in (params or {}).items():
        scope, dot, name = key.partition(".")
        if not dot:
            out[key] = value
        elif scope == algo:
            out[name] = value
    return out


def train(algo: str, task: str, mismatch: str, out: str | Path, demos: str | Path | None = None,
          red: str | Path | None = None, steps: int = 1_000_000, seed: int = 0, ppo: dict | None = None,
          params: dict | None = None, eval_every: int = 25, eval_episodes: int = 5, final_eval_episodes: int = 10,
          checkpoint_every: int = 10, resume: bool = False, show_progress: bool = True) -> dict:
    cls = get_algorithm(algo)
    d = read_demos(demos) if demos is not None else None
    r = load_red(red) if (red is not None and "red" in cls.requires) else None
    cfg = TrainConfig(task=task, mismatch=mismatch, algo=algo, steps=steps, seed=seed, ppo=ppo_config(ppo),
                      algo_params=scoped_params(algo, params), eval_every=eval_every, eval_episodes=eval_episodes,
                      final_eval_episodes=final_eval_episodes, checkpoint_every=checkpoint_every)
    meta = {"stage": "train", "demos": str(demos) if demos else None, "red": str(red) if red else None}
    return run_training(cfg, out, demos=d, red=r, resume=resume, show_progress=show_progress, meta=meta)
