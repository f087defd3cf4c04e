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

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ailo.vec_env import Episodes, VecEnv, eval_env_seed, run_episodes

#: A learner "only survives" when its forward-progress return is below this fraction of its
#: return (the Hopper expert's is about 0.75; standing still's is 0) ...
STANDING_FRACTION = 0.1
#: ... and its episodes last at least this fraction of the time limit (a learner that falls at once
#: has no forward progress either, but it does not survive).
SURVIVAL_FRACTION = 0.5


def only_survives(forward: float | None, ret: float, length: float | None = None,
                  max_steps: int | None = None) -> bool:
    """The "stands still" rule on one evaluation's means: survives (mean episode length at least
    :data:`SURVIVAL_FRACTION` of ``max_steps``, where both are known) with a forward-progress return
    under :data:`STANDING_FRACTION` of its return."""
    if forward is None:
        return False
    if length is not None and max_steps and length < SURVIVAL_FRACTION * max_steps:
        return False
    return bool(forward < STANDING_FRACTION * abs(ret))


@dataclass
class EvalResult(Episodes):
    """What one evaluation measured, per episode (:class:`ailo.vec_env.Episodes`), and its summary."""

    @property
    def episodes(self) -> list:
        """``(obs, next_obs)`` arrays of each recorded episode."""
        return [(t["obs"], t["next_obs"]) for t in self.transitions]

    max_steps: int | None = None
    """The episodes' time limit (for :func:`only_survives`)."""

    @property
    def standing(self) -> bool:
        """Whether the policy only survives (:func:`only_survives`)."""
        return only_survives(None if self.forward is None else float(np.mean(self.forward)),
                             float(np.mean(self.returns)), float(np.mean(self.lengths)), self.max_steps)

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
        ep = run_episodes(self.vec.envs, policy, normalize, [eval_env_seed(self.seed, k) for k in range(self.episodes)],
                          self.vec.max_steps, record=record)
        return EvalResult(ep.returns, ep.lengths, ep.forward, ep.transitions, self.vec.max_steps)

    def close(self) -> None:
        self.vec.close()


def summarize(returns: np.ndarray, expert_mean: float | None) -> dict:
    out = {"return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)),
           "episodes": int(len(returns))}
    if expert_mean:
        out["normalized_return"] = float(np.mean(returns) / expert_mean)
    return out
