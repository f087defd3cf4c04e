"""Evaluation: separate episodes with the policy's mean action, on seeds disjoint from training.

Training envs are seeded with even numbers and evaluation episodes with odd ones
(:func:`ailo.rollout.eval_env_seed`), so an evaluation never replays a training episode. Returns
are the task's true reward; the normalized return divides by the expert's mean return in the
e-MDP (read from the demonstrations).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ailo.rollout import VecEnv, eval_env_seed


class Evaluator:
    """Runs ``episodes`` episodes in parallel, one env each, always from the same eval seeds."""

    def __init__(self, task, mismatch, episodes: int, seed: int):
        self.vec = VecEnv(task, mismatch, episodes, seed)
        self.seed, self.episodes = seed, episodes

    def returns(self, policy, normalize: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        return self.run(policy, normalize)[0]

    def run(self, policy, normalize: Callable[[np.ndarray], np.ndarray], record: bool = False):
        """Returns ``(returns, episodes)``; with ``record``, ``episodes[k] = (obs, next_obs)`` arrays."""
        vec = self.vec
        traj: list[list] = [[] for _ in range(vec.n)]
        obs = np.stack([env.reset(seed=eval_env_seed(self.seed, k))[0] for k, env in enumerate(vec.envs)])
        ret = np.zeros(vec.n)
        length = np.zeros(vec.n, dtype=np.int64)
        alive = np.ones(vec.n, dtype=bool)
        while alive.any():
            idx = np.flatnonzero(alive)
            act, _ = policy.act_np(normalize(obs[idx]), None)
            act = vec.env_action(act)
            for j, i in enumerate(idx):
                o, r, term, _, _ = vec.envs[i].step(act[j])
                if record:
                    traj[i].append((obs[i].copy(), np.asarray(o, dtype=np.float64).copy()))
                obs[i] = o
                ret[i] += r
                length[i] += 1
                if term or length[i] >= vec.max_steps:
                    alive[i] = False
        episodes = [(np.array([p[0] for p in t]), np.array([p[1] for p in t])) for t in traj] if record else []
        return ret, episodes

    def close(self) -> None:
        self.vec.close()


def evaluate(policy, normalize, task, mismatch, episodes: int = 10, seed: int = 0) -> np.ndarray:
    ev = Evaluator(task, mismatch, episodes, seed)
    try:
        return ev.returns(policy, normalize)
    finally:
        ev.close()


def summarize(returns: np.ndarray, expert_mean: float | None) -> dict:
    out = {"return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)),
           "episodes": int(len(returns))}
    if expert_mean:
        out["normalized_return"] = float(np.mean(returns) / expert_mean)
    return out
