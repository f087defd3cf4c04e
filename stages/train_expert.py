"""Stage ``train-expert``: MaxEnt PPO on the env reward in the e-MDP (the ``rl`` algorithm)."""

from __future__ import annotations

from pathlib import Path

from ailo.trainer import TrainConfig
from stages.common import ppo_config, run_training


def train_expert(task: str, out: str | Path, steps: int = 1_000_000, seed: int = 0, mismatch: str = "none",
                 ppo: dict | None = None, eval_every: int = 25, eval_episodes: int = 10, resume: bool = False,
                 show_progress: bool = True) -> dict:
    """Train an expert on ``task`` (under ``mismatch``, default the e-MDP itself) and write ``out``.

    ``ppo`` overrides :class:`ailo.ppo.PPOConfig` fields; reward normalization is on by default
    for expert training (the env reward's scale differs per task).
    """
    overrides = {"normalize_reward": True, **(ppo or {})}
    cfg = TrainConfig(task=task, mismatch=mismatch, algo="rl", steps=steps, seed=seed, ppo=ppo_config(overrides),
                      eval_every=eval_every, eval_episodes=eval_episodes, final_eval_episodes=eval_episodes)
    return run_training(cfg, out, resume=resume, show_progress=show_progress, meta={"stage": "train-expert"})
