"""Stage ``train-expert``: MaxEnt PPO on the env reward in the e-MDP (the ``rl`` algorithm)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ailo.nets import default_entropy_target
from ailo.ppo import PPOConfig
from ailo.tasks import make_env
from ailo.trainer import TrainConfig
from ailo.stages.common import ppo_config, run_training


def expert_ppo(task: str, ppo: dict | None) -> PPOConfig:
    """The expert's PPO settings: ``ppo``'s overrides, and PPO's entropy target at the action space's
    (``-|A|``) unless they name one. A task's own target (:attr:`ailo.tasks.TaskSpec.entropy_target`)
    is the learners' recipe; every expert in results/ was trained at ``-|A|``."""
    cfg = ppo_config(ppo)
    if cfg.entropy_target is None:
        env = make_env(task)
        try:
            cfg = replace(cfg, entropy_target=default_entropy_target(env.action_space))
        finally:
            env.close()
    return cfg


def train_expert(task: str, out: str | Path, mismatch: str = "none", ppo: dict | None = None, resume: bool = False,
                 force: bool = False, show_progress: bool = True, eval_episodes: int | None = None, **run) -> dict:
    """Train an expert on ``task`` (under ``mismatch``, default the e-MDP itself) and write ``out``.

    ``ppo`` overrides :class:`ailo.ppo.PPOConfig` fields (:func:`expert_ppo`); ``run`` the other
    :class:`ailo.trainer.TrainConfig` fields (steps, seed, eval_every). Every evaluation, the final
    one included, runs ``eval_episodes`` episodes (10 by default): ``best_policy/`` is selected by it.
    """
    episodes = eval_episodes or 10
    cfg = TrainConfig(task=task, mismatch=mismatch, algo="rl", ppo=expert_ppo(task, ppo), eval_episodes=episodes,
                      final_eval_episodes=episodes, **{k: v for k, v in run.items() if v is not None})
    return run_training(cfg, out, resume=resume, force=force, show_progress=show_progress,
                        meta={"stage": "train-expert"})
