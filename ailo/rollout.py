"""The rollout batch, the one rollout loop, and GAE.

Every algorithm collects experience through :func:`collect`, which fills a :class:`Batch` shaped
``(n_steps, n_envs, ...)`` (the Stable-Baselines3 layout) from a vector env of
:mod:`ailo.vec_env`: ``(obs[t], next_obs[t])`` is always a real transition of one episode;
``terminated`` marks a true terminal state (no bootstrap), ``truncated`` the time limit
(bootstrap from ``V(next_obs)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from ailo.nets import action_dim
from ailo.vec_env import ParallelVecEnv, VecEnv


@dataclass
class Batch:
    """One rollout, arrays shaped ``(n_steps, n_envs, ...)``; observations are raw (unnormalized)."""

    obs: np.ndarray
    next_obs: np.ndarray
    act: np.ndarray
    """The action the env applied (inside the action bounds)."""
    raw: np.ndarray
    """What the policy sampled (:meth:`ailo.nets.Policy.applied_np` maps it to ``act``)."""
    logp: np.ndarray
    """``log pi(raw|s)`` of the behaviour policy at sampling time (PPO's ratio, the entropy term)."""
    logp_applied: np.ndarray
    """log-likelihood of the applied action under the behaviour policy, computed at collection time
    (the same array as ``logp`` unless the policy clips; importance weights use it)."""
    env_reward: np.ndarray
    """The task's true reward: only the ``rl`` oracle and expert training may use it."""
    terminated: np.ndarray
    truncated: np.ndarray
    episodes: list = field(default_factory=list)
    """``(return, length)`` of every training episode that ended during this rollout."""

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated

    @property
    def n_steps(self) -> int:
        return self.obs.shape[0]

    @property
    def n_envs(self) -> int:
        return self.obs.shape[1]

    def flat(self, name: str) -> np.ndarray:
        x = getattr(self, name)
        return x.reshape(x.shape[0] * x.shape[1], *x.shape[2:])


def collect(vec: VecEnv | ParallelVecEnv, policy, normalize: Callable[[np.ndarray], np.ndarray], n_steps: int,
            rng: np.random.Generator) -> Batch:
    """Run ``policy`` on ``normalize(obs)`` for ``n_steps`` in every env (sampling from ``rng``)."""
    n, od, ad = vec.n, vec.observation_space.shape[0], action_dim(vec.action_space)
    obs = np.empty((n_steps, n, od))
    next_obs = np.empty((n_steps, n, od))
    act = np.empty((n_steps, n, ad))
    raw = np.empty((n_steps, n, ad))
    logp = np.empty((n_steps, n))
    rew = np.empty((n_steps, n))
    term = np.empty((n_steps, n), dtype=bool)
    trunc = np.empty((n_steps, n), dtype=bool)
    episodes = []
    for t in range(n_steps):
        obs[t] = vec.obs
        r, lp = policy.act_np(normalize(vec.obs), rng)
        a = policy.applied_np(r)
        raw[t] = r.reshape(n, ad)
        act[t] = a.reshape(n, ad)
        logp[t] = lp
        next_obs[t], rew[t], term[t], trunc[t], fin = vec.step(a)
        episodes.extend(fin)
    logp_applied = logp
    if policy.applied_differs:
        with torch.no_grad():
            o = torch.as_tensor(normalize(obs.reshape(n_steps * n, od)), dtype=torch.float32)
            x = torch.as_tensor(raw.reshape(n_steps * n, ad), dtype=torch.float32)
            logp_applied = policy.log_prob_applied(o, x).double().numpy().reshape(n_steps, n)
    return Batch(obs, next_obs, act, raw, logp, logp_applied, rew, term, trunc, episodes)


def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray, terminated: np.ndarray,
        done: np.ndarray, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalized advantage estimation over ``(T, N)`` arrays.

    ``next_values[t] = V(next_obs[t])`` is the value of the true successor, so the TD error
    ``r_t + gamma * (1 - terminated_t) * V(s'_t) - V(s_t)`` bootstraps at time-limit truncation and
    not at termination; ``done`` (either) stops the advantage from flowing across episodes.
    Returns ``(advantages, returns)`` with ``returns = advantages + values``.
    """
    T = rewards.shape[0]
    adv = np.zeros_like(rewards, dtype=np.float64)
    nonterminal = 1.0 - terminated.astype(np.float64)
    cont = 1.0 - done.astype(np.float64)
    last = np.zeros(rewards.shape[1:], dtype=np.float64)
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * nonterminal[t] * next_values[t] - values[t]
        last = delta + gamma * lam * cont[t] * last
        adv[t] = last
    return adv, adv + values
