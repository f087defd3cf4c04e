"""Networks shared by every algorithm: MLPs, policies, critics and the running observation normalizer.

Policies have a torch path (for gradients) and a NumPy path (for acting): a 64-64 MLP evaluated on
one observation per env is ~10x faster in NumPy than through torch's dispatcher, and acting is on
the hot path of every rollout. The NumPy copy is refreshed with :meth:`Policy.sync_numpy` after
every update, so both paths always compute the same function.
"""

from __future__ import annotations

import math
from typing import Sequence

import gymnasium as gym
import numpy as np
import torch
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
_LOG_2PI = math.log(2.0 * math.pi)


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int], activation=nn.Tanh, out_gain: float = 1.0) -> nn.Sequential:
    """A fully connected net with orthogonal init (gain sqrt(2) hidden, ``out_gain`` last layer)."""
    layers: list[nn.Module] = []
    last = in_dim
    for h in hidden:
        lin = nn.Linear(last, h)
        nn.init.orthogonal_(lin.weight, math.sqrt(2))
        nn.init.zeros_(lin.bias)
        layers += [lin, activation()]
        last = h
    out = nn.Linear(last, out_dim)
    nn.init.orthogonal_(out.weight, out_gain)
    nn.init.zeros_(out.bias)
    layers.append(out)
    return nn.Sequential(*layers)


class RunningNorm:
    """Running mean/variance of observations (Chan et al. parallel update), float64.

    ``normalize`` maps ``x`` to ``clip((x - mean) / sqrt(var + eps), -clip, clip)``.
    """

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8):
        self.mean = np.zeros(dim, dtype=np.float64)
        self.var = np.ones(dim, dtype=np.float64)
        self.count = 0.0
        self.clip, self.eps = clip, eps
        self._refresh()

    def _refresh(self) -> None:
        self._inv_std = 1.0 / np.sqrt(self.var + self.eps)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.mean.shape[0])
        n = x.shape[0]
        if n == 0:
            return
        b_mean, b_var = x.mean(0), x.var(0)
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta**2 * self.count * n / total
        self.mean = self.mean + delta * n / total
        self.var = m2 / total
        self.count = total
        self._refresh()

    def normalize(self, x: np.ndarray) -> np.ndarray:
        z = (x - self.mean) * self._inv_std
        np.minimum(z, self.clip, out=z)
        np.maximum(z, -self.clip, out=z)
        return z

    def state_dict(self) -> dict:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": float(self.count)}

    def load_state_dict(self, state: dict) -> None:
        self.mean = np.asarray(state["mean"], dtype=np.float64).copy()
        self.var = np.asarray(state["var"], dtype=np.float64).copy()
        self.count = float(state["count"])
        self._refresh()


class Policy(nn.Module):
    """Base for the Gaussian and categorical policies: an MLP from (normalized) obs to parameters."""

    discrete: bool
    body: nn.Sequential

    def sync_numpy(self) -> None:
        """Copy the current weights into the NumPy acting path."""
        self._np = [(m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
                    for m in self.body if isinstance(m, nn.Linear)]
        self._np_extra = self._numpy_extra()

    def _numpy_extra(self):
        return None

    def log_prob_applied(self, obs: torch.Tensor, act: torch.Tensor, low=None, high=None) -> torch.Tensor:
        """log-probability of the action the env applies (the sampled one clipped into ``[low, high]``).

        The same as :meth:`log_prob` unless a subclass's actions can fall outside the env's bounds.
        """
        return self.log_prob(obs, act)

    def _np_forward(self, obs: np.ndarray) -> np.ndarray:
        h = obs
        last = len(self._np) - 1
        for i, (w, b) in enumerate(self._np):
            h = h @ w + b
            if i < last:
                h = np.tanh(h)
        return h


class GaussianPolicy(Policy):
    """Diagonal Gaussian with a state-independent log-std (SPEC section 3)."""

    discrete = False

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), log_std_init: float = 0.0):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.body = mlp(obs_dim, act_dim, hidden, out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))
        self.sync_numpy()

    def _log_std(self) -> torch.Tensor:
        return self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    @staticmethod
    def _log_density(act, mean, log_std):
        """Per-dimension Gaussian log-density of ``act``."""
        z = (act - mean) / log_std.exp()
        return -0.5 * z.pow(2) - log_std - 0.5 * _LOG_2PI

    def log_prob(self, obs, act):
        return self._log_density(act, self.body(obs), self._log_std()).sum(-1)

    def log_prob_applied(self, obs, act, low=None, high=None):
        """log-probability of ``clip(a, low, high)`` under the clipped Gaussian (Fujita & Maeda 2018).

        The env only sees the clipped action, so a coordinate at a bound has the probability mass of
        the Gaussian's tail beyond it, ``Phi((low - mu) / sigma)`` or ``Phi((mu - high) / sigma)``; a
        coordinate inside has the Gaussian density. A sampled ``act`` (raw or clipped) is classified by
        ``act <= low`` / ``act >= high``. Two policies' ratio of these is the importance ratio of the
        transitions they cause, and it stays finite when a mean wanders past the bounds.
        """
        if low is None or high is None:
            return self.log_prob(obs, act)
        low = torch.as_tensor(low, dtype=act.dtype)
        high = torch.as_tensor(high, dtype=act.dtype)
        mean = self.body(obs)
        log_std = self._log_std()
        std = log_std.exp()
        inside = self._log_density(torch.minimum(torch.maximum(act, low), high), mean, log_std)
        below = torch.special.log_ndtr((low - mean) / std)
        above = torch.special.log_ndtr((mean - high) / std)
        out = torch.where(act <= low, below, torch.where(act >= high, above, inside))
        return out.sum(-1)

    def entropy(self) -> torch.Tensor:
        return (self._log_std() + 0.5 * (1.0 + _LOG_2PI)).sum()

    def mean_entropy(self, obs: torch.Tensor) -> torch.Tensor:
        """Mean entropy over ``obs`` (state-independent here)."""
        return self.entropy()

    def _numpy_extra(self):
        log_std = np.clip(self.log_std.detach().double().numpy(), LOG_STD_MIN, LOG_STD_MAX).copy()
        return log_std, np.exp(log_std), log_std.sum() + 0.5 * _LOG_2PI * self.act_dim

    def act_np(self, obs: np.ndarray, rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
        """Sample (or, with ``rng=None``, take the mean) for a batch of normalized observations.

        Returns ``(action, log_prob)``; the action is *not* clipped to the env's bounds.
        """
        mean = self._np_forward(obs)
        if rng is None:
            return mean, np.full(mean.shape[0], np.nan)
        _, std, log_norm = self._np_extra
        noise = rng.standard_normal(mean.shape)
        act = mean + std * noise
        logp = -0.5 * (noise * noise).sum(-1) - log_norm
        return act, logp

    def log_prob_np(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        mean = self._np_forward(obs)
        _, std, log_norm = self._np_extra
        z = (act - mean) / std
        return -0.5 * (z * z).sum(-1) - log_norm


class CategoricalPolicy(Policy):
    """Softmax policy over ``n`` discrete actions (used by the grid world)."""

    discrete = True

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.obs_dim, self.n_actions, self.act_dim = obs_dim, n_actions, 1
        self.body = mlp(obs_dim, n_actions, hidden, out_gain=0.01)
        self.sync_numpy()

    def log_prob(self, obs, act):
        logits = torch.log_softmax(self.body(obs), -1)
        return logits.gather(-1, act.long().reshape(-1, 1)).squeeze(-1)

    def probs(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.body(obs), -1)

    def mean_entropy(self, obs: torch.Tensor) -> torch.Tensor:
        """Mean entropy of the action distribution over the rows of ``obs``."""
        p = self.probs(obs)
        return -(p * torch.log(p.clamp_min(1e-12))).sum(-1).mean()

    def act_np(self, obs, rng):
        logits = self._np_forward(obs)
        logits = logits - logits.max(-1, keepdims=True)
        logp_all = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
        if rng is None:
            act = logp_all.argmax(-1)
            return act.astype(np.int64), logp_all[np.arange(len(act)), act]
        u = rng.random(logp_all.shape[0])
        act = (np.exp(logp_all).cumsum(-1) < u[:, None]).sum(-1).clip(0, self.n_actions - 1)
        return act.astype(np.int64), logp_all[np.arange(len(act)), act]

    def log_prob_np(self, obs, act):
        logits = self._np_forward(obs)
        logits = logits - logits.max(-1, keepdims=True)
        logp_all = logits - np.log(np.exp(logits).sum(-1, keepdims=True))
        return logp_all[np.arange(len(act)), np.asarray(act, dtype=np.int64).reshape(-1)]


def make_policy(obs_space: gym.Space, act_space: gym.Space, hidden: Sequence[int] = (64, 64)) -> Policy:
    if isinstance(act_space, gym.spaces.Discrete):
        return CategoricalPolicy(obs_space.shape[0], int(act_space.n), hidden)
    return GaussianPolicy(obs_space.shape[0], act_space.shape[0], hidden)


def action_dim(act_space: gym.Space) -> int:
    """Width of an action as stored in buffers: 1 for discrete, the Box's size otherwise."""
    return 1 if isinstance(act_space, gym.spaces.Discrete) else int(act_space.shape[0])


def default_entropy_target(act_space: gym.Space) -> float:
    """SPEC: ``-|A|`` for continuous actions. Discrete (grid world): ``0.5 log n`` nats, half the max."""
    if isinstance(act_space, gym.spaces.Discrete):
        return 0.5 * math.log(int(act_space.n))
    return -float(act_space.shape[0])


class ValueNet(nn.Module):
    def __init__(self, obs_dim: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.body = mlp(obs_dim, 1, hidden, out_gain=1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(obs).squeeze(-1)
