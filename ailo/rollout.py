"""Vectorized environments, the one rollout loop, and GAE.

Every algorithm collects experience through :func:`collect`, which fills a :class:`Batch` shaped
``(n_steps, n_envs, ...)`` (the Stable-Baselines3 layout).

Episode boundaries. :class:`VecEnv` resets an env on the *same* step its episode ends and keeps
the true successor state in ``Batch.next_obs``: ``(obs[t], next_obs[t])`` is always a real
transition of one episode, never the last state of one episode paired with the first of the next
(the trap of Gymnasium 1.x's default next-step autoreset). ``terminated`` marks a true terminal
state (no bootstrap); ``truncated`` marks the time limit (bootstrap from ``V(next_obs)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import gymnasium as gym
import numpy as np

from ailo.nets import action_dim
from ailo.tasks import Mismatch, TaskSpec, get_env_state, get_task, make_env, parse_mismatch, set_env_state


def train_env_seed(seed: int, index: int) -> int:
    """Seed of training env ``index``: even numbers. Evaluation uses odd ones (:func:`eval_env_seed`)."""
    return 2 * (seed * 100_000 + index)


def eval_env_seed(seed: int, episode: int) -> int:
    return 2 * (seed * 100_000 + episode) + 1


class VecEnv:
    """``n`` environments stepped in lock-step in this process, with same-step autoreset.

    Time limits are counted here (``task.max_episode_steps``). After each :meth:`step` the
    attribute ``obs`` holds the observations to act on next (reset observations where an
    episode just ended).
    """

    def __init__(self, task: TaskSpec | str, mismatch: Mismatch | str, n_envs: int, seed: int, first_index: int = 0):
        self.task = get_task(task) if isinstance(task, str) else task
        self.mismatch = parse_mismatch(mismatch, self.task) if isinstance(mismatch, str) else mismatch
        self.n = int(n_envs)
        self.seed = int(seed)
        self.first_index = int(first_index)
        self.envs = [make_env(self.task, self.mismatch) for _ in range(self.n)]
        first = self.envs[0]
        self.observation_space: gym.Space = first.observation_space
        self.action_space: gym.Space = first.action_space
        self.discrete = isinstance(self.action_space, gym.spaces.Discrete)
        self.max_steps = int(getattr(first, "max_episode_steps", self.task.max_episode_steps))
        if not self.discrete:
            self.low, self.high = self.action_space.low.astype(np.float64), self.action_space.high.astype(np.float64)
        self.obs = np.zeros((self.n, self.observation_space.shape[0]), dtype=np.float64)
        self.ep_len = np.zeros(self.n, dtype=np.int64)
        self.ep_ret = np.zeros(self.n, dtype=np.float64)

    def reset(self) -> np.ndarray:
        for i, env in enumerate(self.envs):
            self.obs[i] = env.reset(seed=train_env_seed(self.seed, self.first_index + i))[0]
        self.ep_len[:] = 0
        self.ep_ret[:] = 0.0
        return self.obs

    def env_action(self, act: np.ndarray) -> np.ndarray:
        return act.astype(np.int64).reshape(-1) if self.discrete else np.clip(act, self.low, self.high)

    def step(self, act: np.ndarray):
        """Step every env with ``act`` (policy output; clipped to the bounds here).

        Returns ``(next_obs, reward, terminated, truncated, finished)`` where ``next_obs`` is the
        true successor of ``self.obs`` (the final state at an episode end) and ``finished`` is a
        list of ``(return, length)`` of the episodes that ended on this step.
        """
        env_act = self.env_action(act)
        next_obs = np.empty_like(self.obs)
        rew = np.empty(self.n, dtype=np.float64)
        term = np.zeros(self.n, dtype=bool)
        trunc = np.zeros(self.n, dtype=bool)
        finished = []
        for i, env in enumerate(self.envs):
            o, r, te, _, _ = env.step(env_act[i])
            next_obs[i] = o
            rew[i] = r
            self.ep_len[i] += 1
            self.ep_ret[i] += r
            term[i] = te
            trunc[i] = (not te) and self.ep_len[i] >= self.max_steps
            if te or trunc[i]:
                finished.append((float(self.ep_ret[i]), int(self.ep_len[i])))
                self.obs[i] = env.reset()[0]
                self.ep_len[i] = 0
                self.ep_ret[i] = 0.0
            else:
                self.obs[i] = o
        return next_obs, rew, term, trunc, finished

    def state_dict(self) -> dict:
        return {
            "envs": [get_env_state(env) for env in self.envs],
            "obs": self.obs.copy(),
            "ep_len": self.ep_len.copy(),
            "ep_ret": self.ep_ret.copy(),
        }

    def load_state_dict(self, state: dict) -> None:
        if len(state["envs"]) != self.n:
            raise ValueError("checkpoint has a different number of envs")
        for env, s in zip(self.envs, state["envs"]):
            set_env_state(env, s)
        self.obs = np.array(state["obs"], dtype=np.float64)
        self.ep_len = np.array(state["ep_len"], dtype=np.int64)
        self.ep_ret = np.array(state["ep_ret"], dtype=np.float64)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _worker(conn, task: str, mismatch: str, n: int, seed: int, first_index: int) -> None:
    """Subprocess loop of :class:`ParallelVecEnv`: one :class:`VecEnv` share, driven by commands."""
    vec = VecEnv(task, mismatch, n, seed, first_index)
    try:
        while True:
            cmd, data = conn.recv()
            if cmd == "step":
                conn.send((*vec.step(data), vec.obs))
            elif cmd == "reset":
                conn.send(vec.reset())
            elif cmd == "get_state":
                conn.send(vec.state_dict())
            elif cmd == "set_state":
                vec.load_state_dict(data)
                conn.send(True)
            elif cmd == "close":
                break
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        vec.close()
        conn.close()


class ParallelVecEnv:
    """The same ``n`` environments as :class:`VecEnv`, split over ``workers`` processes.

    This process steps the first share while the worker processes step theirs, so a second core
    steps envs during the first core's own stepping. Seeds, autoreset, episode bookkeeping and
    results are those of ``VecEnv(task, mismatch, n, seed)`` exactly (env ``i`` has the same seed
    wherever it lives), and ``state_dict`` has the same layout, so checkpoints are interchangeable.
    """

    def __init__(self, task: TaskSpec | str, mismatch: Mismatch | str, n_envs: int, seed: int, workers: int):
        import multiprocessing as mp

        task = get_task(task) if isinstance(task, str) else task
        mismatch = parse_mismatch(mismatch, task) if isinstance(mismatch, str) else mismatch
        workers = max(1, min(int(workers), int(n_envs)))
        sizes = [len(part) for part in np.array_split(np.arange(n_envs), workers)]
        self.offsets = np.cumsum([0] + sizes)
        self.local = VecEnv(task, mismatch, sizes[0], seed, 0)
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        for k in range(1, workers):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(child, task.name, str(mismatch), sizes[k], seed,
                                                     int(self.offsets[k])), daemon=True)
            proc.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(proc)
        self.task, self.mismatch, self.n, self.seed = task, mismatch, int(n_envs), int(seed)
        self.observation_space, self.action_space = self.local.observation_space, self.local.action_space
        self.discrete, self.max_steps = self.local.discrete, self.local.max_steps
        self.env_action = self.local.env_action
        self.obs = np.zeros((self.n, self.observation_space.shape[0]), dtype=np.float64)

    def _shares(self, x):
        return [x[self.offsets[k]:self.offsets[k + 1]] for k in range(1, len(self.offsets) - 1)]

    def reset(self) -> np.ndarray:
        for c in self.conns:
            c.send(("reset", None))
        parts = [self.local.reset().copy()] + [c.recv() for c in self.conns]
        self.obs = np.concatenate(parts)
        return self.obs

    def step(self, act: np.ndarray):
        for c, a in zip(self.conns, self._shares(act)):
            c.send(("step", a))
        first = self.local.step(act[: self.offsets[1]])
        parts = [(*first, self.local.obs)] + [c.recv() for c in self.conns]
        next_obs = np.concatenate([p[0] for p in parts])
        rew = np.concatenate([p[1] for p in parts])
        term = np.concatenate([p[2] for p in parts])
        trunc = np.concatenate([p[3] for p in parts])
        finished = [e for p in parts for e in p[4]]
        self.obs = np.concatenate([p[5] for p in parts])
        return next_obs, rew, term, trunc, finished

    def state_dict(self) -> dict:
        for c in self.conns:
            c.send(("get_state", None))
        parts = [self.local.state_dict()] + [c.recv() for c in self.conns]
        return {"envs": [e for p in parts for e in p["envs"]], "obs": np.concatenate([p["obs"] for p in parts]),
                "ep_len": np.concatenate([p["ep_len"] for p in parts]),
                "ep_ret": np.concatenate([p["ep_ret"] for p in parts])}

    def load_state_dict(self, state: dict) -> None:
        if len(state["envs"]) != self.n:
            raise ValueError("checkpoint has a different number of envs")
        bounds = list(zip(self.offsets[:-1], self.offsets[1:]))
        shares = [{"envs": state["envs"][a:b], "obs": np.asarray(state["obs"])[a:b],
                   "ep_len": np.asarray(state["ep_len"])[a:b], "ep_ret": np.asarray(state["ep_ret"])[a:b]}
                  for a, b in bounds]
        self.local.load_state_dict(shares[0])
        for c, share in zip(self.conns, shares[1:]):
            c.send(("set_state", share))
        for c in self.conns:
            c.recv()
        self.obs = np.array(state["obs"], dtype=np.float64)

    def close(self) -> None:
        for c in self.conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        self.local.close()
        self.conns, self.procs = [], []


def make_vec_env(task, mismatch, n_envs: int, seed: int, workers: int = 1):
    """:class:`VecEnv` in this process, or :class:`ParallelVecEnv` over ``workers`` processes."""
    if workers <= 1 or n_envs <= 1:
        return VecEnv(task, mismatch, n_envs, seed)
    return ParallelVecEnv(task, mismatch, n_envs, seed, workers)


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
        import torch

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
