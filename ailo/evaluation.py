"""Evaluation: separate episodes with the policy's mean action, on seeds disjoint from training.

Training envs are seeded with even numbers and evaluation episodes with odd ones
(:func:`ailo.rollout.eval_env_seed`), so an evaluation never replays a training episode. Returns
are the task's true reward; the normalized return divides by the expert's mean return in the
e-MDP (read from the demonstrations).

Beside the return, every episode's *forward-progress* part is summed (Gymnasium's
``reward_forward``, on the tasks that report it): standing still earns a locomotion task's
healthy reward (about 1,000 on Hopper) with no forward part, so a return alone can pass a learner
that only survives for one that imitates. :data:`STANDING_FRACTION` sets the flag for that case.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ailo.rollout import VecEnv, eval_env_seed

#: A learner "only survives" when its forward-progress return is below this fraction of its
#: return (the Hopper expert's is about 0.75; standing still's is 0).
STANDING_FRACTION = 0.1


@dataclass
class EvalResult:
    """What one evaluation measured, per episode."""

    returns: np.ndarray
    lengths: np.ndarray
    forward: np.ndarray | None
    """Summed ``reward_forward`` of each episode (None where the env does not report it)."""
    episodes: list = field(default_factory=list)
    """With ``record``: ``(obs, next_obs)`` arrays of each episode."""

    @property
    def standing(self) -> bool:
        """Whether the policy only survives: its forward progress is a negligible part of its return."""
        if self.forward is None:
            return False
        return bool(np.mean(self.forward) < STANDING_FRACTION * abs(np.mean(self.returns)))

    def summary(self, expert_mean: float | None = None, prefix: str = "") -> dict:
        out = {f"{prefix}return": float(np.mean(self.returns)), f"{prefix}return_std": float(np.std(self.returns)),
               f"{prefix}length": float(np.mean(self.lengths))}
        if expert_mean:
            out[f"{prefix}normalized"] = float(np.mean(self.returns) / expert_mean)
        if self.forward is not None:
            out[f"{prefix}forward"] = float(np.mean(self.forward))
            out[f"{prefix}standing"] = float(self.standing)
        return out


class Evaluator:
    """Runs ``episodes`` episodes in parallel, one env each, always from the same eval seeds."""

    def __init__(self, task, mismatch, episodes: int, seed: int):
        self.vec = VecEnv(task, mismatch, episodes, seed)
        self.seed, self.episodes = seed, episodes

    def returns(self, policy, normalize: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        return self.run(policy, normalize).returns

    def run(self, policy, normalize: Callable[[np.ndarray], np.ndarray], record: bool = False) -> EvalResult:
        """Every episode of ``policy``'s mean action to its end (termination or the time limit)."""
        vec = self.vec
        traj: list[list] = [[] for _ in range(vec.n)]
        obs = np.stack([env.reset(seed=eval_env_seed(self.seed, k))[0] for k, env in enumerate(vec.envs)])
        ret = np.zeros(vec.n)
        fwd = np.zeros(vec.n)
        has_forward = True
        length = np.zeros(vec.n, dtype=np.int64)
        alive = np.ones(vec.n, dtype=bool)
        while alive.any():
            idx = np.flatnonzero(alive)
            raw, _ = policy.act_np(normalize(obs[idx]), None)
            act = vec.env_action(policy.applied_np(raw))
            for j, i in enumerate(idx):
                o, r, term, _, info = vec.envs[i].step(act[j])
                if record:
                    traj[i].append((obs[i].copy(), np.asarray(o, dtype=np.float64).copy()))
                obs[i] = o
                ret[i] += r
                if "reward_forward" in info:
                    fwd[i] += float(info["reward_forward"])
                else:
                    has_forward = False
                length[i] += 1
                if term or length[i] >= vec.max_steps:
                    alive[i] = False
        episodes = [(np.array([p[0] for p in t]), np.array([p[1] for p in t])) for t in traj] if record else []
        return EvalResult(ret, length, fwd if has_forward else None, episodes)

    def close(self) -> None:
        self.vec.close()


def summarize(returns: np.ndarray, expert_mean: float | None) -> dict:
    out = {"return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)),
           "episodes": int(len(returns))}
    if expert_mean:
        out["normalized_return"] = float(np.mean(returns) / expert_mean)
    return out
