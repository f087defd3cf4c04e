"""Vectorized environments, their seeds and exact state capture, and the one episode runner.

:class:`VecEnv` steps ``n`` environments in lock-step in this process; :class:`ParallelVecEnv`
steps the same envs split over worker processes, with identical results. Both reset an env on the
*same* step its episode ends and return the true successor state, so ``(obs[t], next_obs[t])`` is
always a real transition of one episode (never the last state of one episode paired with the
first of the next, the trap of Gymnasium 1.x's next-step autoreset). Time limits are counted here
(``task.max_episode_steps``): ``terminated`` marks a true terminal state, ``truncated`` the limit.

:func:`run_episodes` plays whole episodes of a policy (evaluation, demonstration recording,
rendering and the reward probe all use it).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable

import gymnasium as gym
import numpy as np

from ailo.gridworld import GridWorld
from ailo.tasks import Mismatch, TaskSpec, get_task, make_env, mujoco, parse_mismatch


def train_env_seed(seed: int, index: int) -> int:
    """Seed of training env ``index``: even numbers. Evaluation uses odd ones (:func:`eval_env_seed`)."""
    return 2 * (seed * 100_000 + index)


def eval_env_seed(seed: int, episode: int) -> int:
    return 2 * (seed * 100_000 + episode) + 1


# -- exact state capture (for resuming a killed run) ----------------------------------------------

def get_env_state(env: gym.Env) -> dict:
    """Everything needed to continue ``env`` bit-for-bit: physics state and the env's RNG."""
    base = env.unwrapped
    state: dict = {"np_random": base.np_random.bit_generator.state}
    if isinstance(base, GridWorld):
        state["grid"] = base.get_state()
    else:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(base.model, spec), dtype=np.float64)
        mujoco.mj_getState(base.model, base.data, buf, spec)
        state["mj_state"] = buf
    return state


def set_env_state(env: gym.Env, state: dict) -> None:
    base = env.unwrapped
    base.np_random.bit_generator.state = state["np_random"]
    if isinstance(base, GridWorld):
        base.set_state_dict(state["grid"])
    else:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        # No mj_forward: the next mj_step recomputes every derived quantity from this state, and the
        # pending observation is restored by the caller.
        mujoco.mj_setState(base.model, base.data, np.asarray(state["mj_state"], dtype=np.float64), spec)


# -- vector envs ----------------------------------------------------------------------------------

class VecEnv:
    """``n`` environments stepped in lock-step in this process, with same-step autoreset.

    After each :meth:`step` the attribute ``obs`` holds the observations to act on next (reset
    observations where an episode just ended).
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

    def step(self, act: np.ndarray, out: dict | None = None):
        """Step every env with ``act`` (clipped to the bounds here).

        Returns ``(next_obs, reward, terminated, truncated, finished)`` where ``next_obs`` is the
        true successor of ``self.obs`` (the final state at an episode end) and ``finished`` is a
        list of ``(return, length)`` of the episodes that ended on this step, in env order. With
        ``out`` (arrays named like the outputs, and ``fin_ret``/``fin_len``/``fin``), results are
        written there instead of into new arrays.
        """
        env_act = self.env_action(act)
        if out is None:
            next_obs = np.empty_like(self.obs)
            rew = np.empty(self.n, dtype=np.float64)
            term = np.zeros(self.n, dtype=bool)
            trunc = np.zeros(self.n, dtype=bool)
        else:
            next_obs, rew, term, trunc = out["next_obs"], out["rew"], out["term"], out["trunc"]
            out["fin"][:] = False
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
                if out is not None:
                    out["fin"][i], out["fin_ret"][i], out["fin_len"][i] = True, self.ep_ret[i], self.ep_len[i]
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


def _shared_layout(n: int, obs_dim: int, act_dim: int) -> dict:
    """Names, shapes and dtypes of the arrays a worker shares with the parent (one step's traffic)."""
    return {"act": ((n, act_dim), np.float64), "next_obs": ((n, obs_dim), np.float64), "obs": ((n, obs_dim), np.float64),
            "rew": ((n,), np.float64), "term": ((n,), np.bool_), "trunc": ((n,), np.bool_), "fin": ((n,), np.bool_),
            "fin_ret": ((n,), np.float64), "fin_len": ((n,), np.int64)}


def _shared_arrays(buf, layout: dict) -> dict:
    out, offset = {}, 0
    for name, (shape, dtype) in layout.items():
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        out[name] = np.ndarray(shape, dtype=dtype, buffer=buf, offset=offset)
        offset += -(-size // 8) * 8
    return out


def _shared_size(layout: dict) -> int:
    return sum(-(-int(np.prod(shape)) * np.dtype(dtype).itemsize // 8) * 8 for shape, dtype in layout.values())


#: how long a waiting process polls its pipe before it blocks. A blocked process must be woken by
#: the kernel (on a VM, through the hypervisor), which costs more than a whole env step; polling
#: for a moment keeps both sides awake through a rollout, and the wait between rollouts (the
#: update) still sleeps.
SPIN_S = 2e-3


_yield = getattr(os, "sched_yield", lambda: None)


def _recv_bytes(conn) -> bytes:
    """``conn.recv_bytes()``, polling (and yielding the core) for up to :data:`SPIN_S` first."""
    if not conn.poll(0):
        deadline = time.perf_counter() + SPIN_S
        while not conn.poll(0) and time.perf_counter() < deadline:
            _yield()
    return conn.recv_bytes()


def _worker(conn, shm_name: str, task: str, mismatch: str, n: int, seed: int, first_index: int) -> None:
    """Subprocess loop of :class:`ParallelVecEnv`: one :class:`VecEnv` share, stepped on a one-byte
    signal with its inputs and outputs in shared memory; other commands are pickled messages."""
    from multiprocessing import shared_memory

    vec = VecEnv(task, mismatch, n, seed, first_index)
    shm = shared_memory.SharedMemory(name=shm_name)
    arrays = _shared_arrays(shm.buf, _shared_layout(n, vec.observation_space.shape[0], _act_width(vec)))
    try:
        while True:
            msg = _recv_bytes(conn)
            if msg == b"s":
                vec.step(arrays["act"], arrays)
                arrays["obs"][:] = vec.obs
                conn.send_bytes(b"d")
                continue
            import pickle

            cmd, data = pickle.loads(msg)
            if cmd == "reset":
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
        del arrays
        shm.close()
        vec.close()
        conn.close()


def _act_width(vec: VecEnv) -> int:
    return 1 if vec.discrete else int(vec.action_space.shape[0])


class ParallelVecEnv:
    """The same ``n`` environments as :class:`VecEnv`, split over ``workers`` processes.

    This process steps the first share while the workers step theirs. A step costs one byte each
    way per worker: actions and results travel through shared memory. Seeds, autoreset, episode
    bookkeeping and results are those of ``VecEnv(task, mismatch, n, seed)`` exactly (env ``i`` has
    the same seed wherever it lives), and ``state_dict`` has the same layout, so checkpoints are
    interchangeable.
    """

    def __init__(self, task: TaskSpec | str, mismatch: Mismatch | str, n_envs: int, seed: int, workers: int):
        import multiprocessing as mp
        from multiprocessing import shared_memory

        task = get_task(task) if isinstance(task, str) else task
        mismatch = parse_mismatch(mismatch, task) if isinstance(mismatch, str) else mismatch
        workers = max(1, min(int(workers), int(n_envs)))
        sizes = [len(part) for part in np.array_split(np.arange(n_envs), workers)]
        self.offsets = np.cumsum([0] + sizes)
        self.local = VecEnv(task, mismatch, sizes[0], seed, 0)
        obs_dim, act_dim = self.local.observation_space.shape[0], _act_width(self.local)
        ctx = mp.get_context("spawn")
        self.conns, self.procs, self.shms, self.shared = [], [], [], []
        try:
            for k in range(1, workers):
                layout = _shared_layout(sizes[k], obs_dim, act_dim)
                shm = shared_memory.SharedMemory(create=True, size=max(_shared_size(layout), 8))
                self.shms.append(shm)
                self.shared.append(_shared_arrays(shm.buf, layout))
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, shm.name, task.name, str(mismatch), sizes[k], seed,
                                                         int(self.offsets[k])), daemon=True)
                proc.start()
                child.close()
                self.conns.append(parent)
                self.procs.append(proc)
        except BaseException:
            self.close()
            raise
        self.task, self.mismatch, self.n, self.seed = task, mismatch, int(n_envs), int(seed)
        self.observation_space, self.action_space = self.local.observation_space, self.local.action_space
        self.discrete, self.max_steps = self.local.discrete, self.local.max_steps
        self.env_action = self.local.env_action
        self.obs = np.zeros((self.n, obs_dim), dtype=np.float64)

    def _call(self, conn, cmd: str, data=None) -> None:
        import pickle

        conn.send_bytes(pickle.dumps((cmd, data)))

    def reset(self) -> np.ndarray:
        for c in self.conns:
            self._call(c, "reset")
        parts = [self.local.reset().copy()] + [c.recv() for c in self.conns]
        self.obs = np.concatenate(parts)
        return self.obs

    def step(self, act: np.ndarray):
        act = np.asarray(act, dtype=np.float64).reshape(self.n, -1)
        for k, c in enumerate(self.conns):
            self.shared[k]["act"][:] = act[self.offsets[k + 1]:self.offsets[k + 2]]
            c.send_bytes(b"s")
        first = self.local.step(act[: self.offsets[1]])
        for c in self.conns:
            if _recv_bytes(c) != b"d":
                raise RuntimeError("env worker answered out of turn")
        next_obs = np.concatenate([first[0]] + [s["next_obs"] for s in self.shared])
        rew = np.concatenate([first[1]] + [s["rew"] for s in self.shared])
        term = np.concatenate([first[2]] + [s["term"] for s in self.shared])
        trunc = np.concatenate([first[3]] + [s["trunc"] for s in self.shared])
        finished = list(first[4])
        for s in self.shared:
            finished.extend((float(s["fin_ret"][i]), int(s["fin_len"][i])) for i in np.flatnonzero(s["fin"]))
        self.obs = np.concatenate([self.local.obs] + [s["obs"] for s in self.shared])
        return next_obs, rew, term, trunc, finished

    def state_dict(self) -> dict:
        for c in self.conns:
            self._call(c, "get_state")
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
            self._call(c, "set_state", share)
        for c in self.conns:
            c.recv()
        self.obs = np.array(state["obs"], dtype=np.float64)

    def close(self) -> None:
        for c in self.conns:
            try:
                self._call(c, "close")
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        self.shared = []
        for shm in self.shms:
            shm.close()
            shm.unlink()
        self.local.close() if hasattr(self, "local") else None
        self.conns, self.procs, self.shms = [], [], []


def make_vec_env(task, mismatch, n_envs: int, seed: int, workers: int = 1):
    """:class:`VecEnv` in this process, or :class:`ParallelVecEnv` over ``workers`` processes."""
    if workers <= 1 or n_envs <= 1:
        return VecEnv(task, mismatch, n_envs, seed)
    return ParallelVecEnv(task, mismatch, n_envs, seed, workers)


# -- the episode runner ---------------------------------------------------------------------------

@dataclass
class Episodes:
    """What :func:`run_episodes` measured, per episode."""

    returns: np.ndarray
    lengths: np.ndarray
    forward: np.ndarray | None
    """Summed ``reward_forward`` of each episode (None where the env does not report it)."""
    transitions: list = field(default_factory=list)
    """With ``record``: ``{"obs", "act", "next_obs", "reward", "terminated"}`` arrays of each episode."""


def run_episodes(envs: list, policy, normalize: Callable[[np.ndarray], np.ndarray], seeds: list[int],
                 max_steps: int, record: bool = False, rng: np.random.Generator | None = None,
                 on_step: Callable[[int, gym.Env], None] | None = None) -> Episodes:
    """One episode per env (reset with ``seeds[i]``), all stepped together to their ends
    (termination or ``max_steps``). The policy acts on ``normalize(obs)`` with its mean action, or
    samples from ``rng``; ``on_step(i, env)`` is called after each of env ``i``'s steps."""
    n = len(envs)
    low = getattr(envs[0].action_space, "low", None)
    high = getattr(envs[0].action_space, "high", None)
    discrete = isinstance(envs[0].action_space, gym.spaces.Discrete)
    traj: list[list] = [[] for _ in range(n)]
    obs = np.stack([np.asarray(env.reset(seed=s)[0], dtype=np.float64) for env, s in zip(envs, seeds)])
    ret = np.zeros(n)
    fwd = np.zeros(n)
    has_forward = True
    length = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)
    while alive.any():
        idx = np.flatnonzero(alive)
        raw, _ = policy.act_np(normalize(obs[idx]), rng)
        act = policy.applied_np(raw)
        act = act.astype(np.int64).reshape(-1) if discrete else np.clip(act, low, high)
        for j, i in enumerate(idx):
            o, r, term, _, info = envs[i].step(act[j])
            if record:
                traj[i].append((obs[i].copy(), np.array(act[j], dtype=np.float64), np.asarray(o, dtype=np.float64),
                                float(r), bool(term)))
            obs[i] = o
            ret[i] += r
            if "reward_forward" in info:
                fwd[i] += float(info["reward_forward"])
            else:
                has_forward = False
            length[i] += 1
            if on_step is not None:
                on_step(i, envs[i])
            if term or length[i] >= max_steps:
                alive[i] = False
    transitions = [{"obs": np.array([p[0] for p in t]), "act": np.array([p[1] for p in t]).reshape(len(t), -1),
                    "next_obs": np.array([p[2] for p in t]), "reward": np.array([p[3] for p in t]),
                    "terminated": np.array([p[4] for p in t], dtype=bool)} for t in traj] if record else []
    return Episodes(ret, length, fwd if has_forward else None, transitions)
