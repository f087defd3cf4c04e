"""ailo's mismatched environments in the Gymnasium registry.

``import ailo`` registers one id per task: ``ailo/Hopper-v5``, ``ailo/HalfCheetah-v5``,
``ailo/Walker2d-v5``, ``ailo/Ant-v5``, ``ailo/Humanoid-v5`` and ``ailo/GridWorld-v0``. The mismatch is
a keyword, so Stable-Baselines3, CleanRL or any Gymnasium user can train in an l-MDP::

    import gymnasium as gym
    import ailo  # noqa: F401  (or: gym.make("ailo:ailo/Hopper-v5", ...), which imports it)

    env = gym.make("ailo/Hopper-v5", mismatch="heavy:2")

The env is the task's Gymnasium environment with the mismatch applied to its compiled model, under
Gymnasium's usual wrappers (a time limit of the task's episode length, the passive checker).
"""

from __future__ import annotations

#: Gymnasium id -> ailo task name.
IDS = {"ailo/Hopper-v5": "hopper", "ailo/HalfCheetah-v5": "halfcheetah", "ailo/Walker2d-v5": "walker",
       "ailo/Ant-v5": "ant", "ailo/Humanoid-v5": "humanoid", "ailo/GridWorld-v0": "grid"}


def make_mismatched(task: str, mismatch: str = "none", **env_kwargs):
    """The entry point of every ailo id: ``ailo.tasks.make_env(task, mismatch)``."""
    from ailo.tasks import make_env

    return make_env(task, mismatch, **env_kwargs)


def register_envs() -> None:
    from gymnasium.envs.registration import register, registry

    for env_id, task in IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point="ailo.registration:make_mismatched", kwargs={"task": task},
                     max_episode_steps=20 if task == "grid" else 1000)


__all__ = ["IDS", "make_mismatched", "register_envs"]
