"""Stage ``train``: one imitation (or oracle) run in the l-MDP with ``--algo``."""

from __future__ import annotations

from pathlib import Path

from ailo.algorithms import build_params, get_algorithm
from ailo.demos import load_demos
from ailo.errors import AiloError
from ailo.red import load_red
from ailo.trainer import TrainConfig
from ailo.stages.common import ppo_config, run_training


def scoped_params(algo: str, params: dict | None) -> dict:
    """``KEY=VALUE`` applies to any algorithm; ``ALGO.KEY=VALUE`` only to ``ALGO`` (so one command
    line or pipeline can carry settings for several algorithms)."""
    from ailo.algorithms import algorithm_names

    out = {}
    for key, value in (params or {}).items():
        scope, dot, name = key.partition(".")
        if not dot:
            out[key] = value
            continue
        if scope not in algorithm_names():
            raise AiloError(f"--param {key}: {scope!r} is not an algorithm: write KEY=VALUE, or ALGO.KEY=VALUE with "
                            f"ALGO one of {', '.join(algorithm_names())}")
        if scope == algo:
            out[name] = value
    return out


def train(algo: str, task: str, mismatch: str, out: str | Path, demos: str | Path | None = None,
          red: str | Path | None = None, ppo: dict | None = None, params: dict | None = None,
          resume: bool = False, force: bool = False, show_progress: bool = True, transitions: int | None = None,
          expert_return: float | None = None, **run) -> dict:
    """``run``: the other :class:`ailo.trainer.TrainConfig` fields (steps, seed, eval_every, ...)."""
    cls = get_algorithm(algo)
    cfg = TrainConfig(task=task, mismatch=mismatch, algo=algo, ppo=ppo_config(ppo),
                      algo_params=scoped_params(algo, params), **{k: v for k, v in run.items() if v is not None})
    build_params(cls.Params, cfg.algo_params, what=f"--algo {algo}", given=True)   # what the user named is read
    d = load_demos(demos, task=task, transitions=transitions, expert_return=expert_return) if demos is not None else None
    r = load_red(red) if (red is not None and "red" in cls.requires) else None
    if r is not None and d is not None:
        r.check_demos(d)
    meta = {"stage": "train", "demos": str(demos) if demos else None, "red": str(red) if red else None}
    return run_training(cfg, out, demos=d, red=r, resume=resume, force=force, show_progress=show_progress, meta=meta)
