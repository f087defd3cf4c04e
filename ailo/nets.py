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
import torch.nn.functional as F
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


def fit_regression(net: nn.Module, opt: torch.optim.Optimizer, x: torch.Tensor, y: torch.Tensor, epochs: int,
                   batch: int, rng: np.random.Generator) -> list[float]:
    """``epochs`` passes of mean-squared-error regression of ``net(x)`` onto ``y`` in shuffled minibatches
    of ``batch`` rows (the last one may be smaller); returns the losses of the last pass."""
    losses: list[float] = []
    for _ in range(epochs):
        losses = []
        order = rng.permutation(len(x))
        for i in range(0, len(x), batch):
            idx = torch.as_tensor(order[i:i + batch])
            loss = (net(x[idx]) - y[idx]).pow(2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
    return losses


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

    def floor_std(self, min_std: float) -> None:
        """Raise every column's variance to at least ``min_std ** 2`` (a near-constant column would
        otherwise be blown up by its tiny std)."""
        self.var = np.maximum(self.var, float(min_std) ** 2)
        self._refresh()

    @property
    def std(self) -> np.ndarray:
        """``sqrt(var + eps)``: the scale :meth:`normalize` divides by."""
        return 1.0 / self._inv_std

    @property
    def rms(self) -> np.ndarray:
        """``sqrt(mean**2 + var + eps)``: the root mean square, a scale for signals whose mean is not
        removed (unlike :attr:`std`, it is 1 for a constant 1, not ``sqrt(eps)``)."""
        return np.sqrt(self.mean**2 + self.var + self.eps)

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
    """Base of every policy: an MLP from (normalized) observations to distribution parameters.

    A policy samples a *raw* action (what its distribution is over) and the env receives the
    *applied* action :meth:`applied_np` makes of it (the same, clipped or squashed into the bounds).
    ``log_prob(obs, raw)`` is the density PPO's ratio uses; ``log_prob_applied(obs, raw)`` the
    likelihood of the action the env applied (they differ only for the clipped Gaussian).
    """

    discrete: bool
    kind: str
    body: nn.Sequential

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        out = super().load_state_dict(state_dict, strict=strict, assign=assign)
        self.sync_numpy()        # the NumPy acting path follows the loaded weights
        return out

    def sync_numpy(self) -> None:
        """Copy the current weights into the NumPy acting path."""
        self._np = [(m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
                    for m in self.body if isinstance(m, nn.Linear)]
        self._np_extra = self._numpy_extra()

    def _numpy_extra(self):
        return None

    def log_prob_applied(self, obs: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        """log-likelihood of the applied action made of ``raw`` (:meth:`log_prob` unless overridden)."""
        return self.log_prob(obs, raw)

    @property
    def applied_differs(self) -> bool:
        """Whether :meth:`log_prob_applied` differs from :meth:`log_prob`."""
        return False

    def applied_np(self, raw: np.ndarray) -> np.ndarray:
        """The action the env receives for a raw sample."""
        return raw

    def raw_from_applied(self, applied: np.ndarray) -> np.ndarray:
        """A raw action whose applied action is ``applied`` (for behavioural cloning on env actions)."""
        return applied

    def mean_applied_np(self, obs: np.ndarray) -> np.ndarray:
        """The applied action of the distribution's mean (its mode, for a categorical policy) for a
        batch of normalized observations."""
        return self.applied_np(self.act_np(obs, None)[0])

    def entropy_terms(self, obs: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Differentiable per-row entropy of the applied action at ``obs`` (``eps``: standard normal
        noise of the action's shape, for policies whose entropy is a Monte Carlo estimate)."""
        return self.mean_entropy(obs).expand(obs.shape[0])

    def entropy_estimate(self, obs: torch.Tensor, rng: np.random.Generator) -> float:
        """Mean entropy of the *applied* action over ``obs`` (what the alpha update holds at its target)."""
        with torch.no_grad():
            return float(self.mean_entropy(obs))

    def _np_forward(self, obs: np.ndarray) -> np.ndarray:
        h = obs
        last = len(self._np) - 1
        for i, (w, b) in enumerate(self._np):
            h = h @ w + b
            if i < last:
                h = np.tanh(h)
        return h


class _DiagGaussian(Policy):
    """Shared by the Gaussian policies: a mean MLP and a state-independent log-std."""

    discrete = False

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], low, high, log_std_init: float):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.body = mlp(obs_dim, act_dim, hidden, out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))
        low = -np.ones(act_dim) if low is None else np.broadcast_to(np.asarray(low, np.float64), (act_dim,))
        high = np.ones(act_dim) if high is None else np.broadcast_to(np.asarray(high, np.float64), (act_dim,))
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise ValueError("action bounds must be finite with high > low")
        self.low, self.high = low.copy(), high.copy()
        self._low_t = torch.as_tensor(self.low, dtype=torch.float32)
        self._high_t = torch.as_tensor(self.high, dtype=torch.float32)
        self.sync_numpy()

    def _log_std(self) -> torch.Tensor:
        return self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    @staticmethod
    def _log_density(x, mean, log_std):
        """Per-dimension Gaussian log-density of ``x``."""
        z = (x - mean) / log_std.exp()
        return -0.5 * z.pow(2) - log_std - 0.5 * _LOG_2PI

    def _numpy_extra(self):
        log_std = np.clip(self.log_std.detach().double().numpy(), LOG_STD_MIN, LOG_STD_MAX).copy()
        return log_std, np.exp(log_std), log_std.sum() + 0.5 * _LOG_2PI * self.act_dim

    def _sample_np(self, obs: np.ndarray, rng: np.random.Generator | None):
        """``(raw, Gaussian log-density of raw)``; the mean (and NaN) with ``rng=None``."""
        mean = self._np_forward(obs)
        if rng is None:
            return mean, np.full(mean.shape[0], np.nan)
        _, std, log_norm = self._np_extra
        noise = rng.standard_normal(mean.shape)
        return mean + std * noise, -0.5 * (noise * noise).sum(-1) - log_norm


class GaussianPolicy(_DiagGaussian):
    """Diagonal Gaussian whose samples the env clips into the action bounds (``policy=gaussian``).

    Its density is over the raw sample, so its entropy keeps growing with the std even where every
    sample is clipped to a bound; :class:`SquashedGaussianPolicy` is the bounded alternative.
    """

    kind = "gaussian"

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), log_std_init: float = 0.0,
                 low=None, high=None):
        super().__init__(obs_dim, act_dim, hidden, low, high, log_std_init)

    @property
    def applied_differs(self) -> bool:
        return True

    def log_prob(self, obs, raw):
        return self._log_density(raw, self.body(obs), self._log_std()).sum(-1)

    def log_prob_applied(self, obs, raw):
        """log-probability of ``clip(raw, low, high)`` under the clipped Gaussian (Fujita & Maeda 2018).

        A coordinate at a bound has the mass of the Gaussian's tail beyond it, ``Phi((low - mu) / sigma)``
        or ``Phi((mu - high) / sigma)``; one inside has the Gaussian density. Two policies' ratio of
        these is the importance ratio of the transitions they cause, finite wherever the means go.
        """
        low, high = self._low_t, self._high_t
        mean = self.body(obs)
        log_std = self._log_std()
        std = log_std.exp()
        inside = self._log_density(torch.minimum(torch.maximum(raw, low), high), mean, log_std)
        below = torch.special.log_ndtr((low - mean) / std)
        above = torch.special.log_ndtr((mean - high) / std)
        out = torch.where(raw <= low, below, torch.where(raw >= high, above, inside))
        return out.sum(-1)

    def entropy(self) -> torch.Tensor:
        return (self._log_std() + 0.5 * (1.0 + _LOG_2PI)).sum()

    def mean_entropy(self, obs: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
        """Entropy of the (unclipped) Gaussian, state-independent here."""
        return self.entropy()

    def act_np(self, obs: np.ndarray, rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
        """Sample (or, with ``rng=None``, take the mean) for a batch of normalized observations.

        Returns ``(raw, log_prob)``; :meth:`applied_np` clips ``raw`` into the bounds.
        """
        return self._sample_np(obs, rng)

    def applied_np(self, raw):
        return np.clip(raw, self.low, self.high)


class SquashedGaussianPolicy(_DiagGaussian):
    """Gaussian squashed into the action bounds: ``a = c + h * tanh(u)``, ``u ~ N(mu(s), sigma^2)``.

    ``c`` and ``h`` are the bounds' centre and half-width. The density of the applied action is
    ``N(u; mu, sigma) / prod_i h_i (1 - tanh(u_i)^2)`` (the change of variables of SAC, Haarnoja et
    al. 2018), so its entropy is that of the action the env receives: bounded above by the uniform
    distribution's ``sum_i log(2 h_i)``, and the entropy target means what it says. There is no
    closed form; :meth:`entropy_estimate` is the Monte Carlo mean of ``-log pi(a|s)``.
    """

    kind = "tanh"
    _EDGE = 1.0 - 1e-3
    """:meth:`raw_from_applied` maps an action at a bound to ``atanh(+-0.999)`` (about +-3.8), not +-inf."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), log_std_init: float = 0.0,
                 low=None, high=None):
        super().__init__(obs_dim, act_dim, hidden, low, high, log_std_init)
        self.centre, self.half = (self.high + self.low) / 2.0, (self.high - self.low) / 2.0
        self._log_half = float(np.log(self.half).sum())

    def _log_det(self, u: torch.Tensor) -> torch.Tensor:
        """``sum_i log(h_i (1 - tanh(u_i)^2))``, written stably as ``2 (log 2 - u - softplus(-2u))``."""
        return (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1) + self._log_half

    @staticmethod
    def _log_det_np(u: np.ndarray) -> np.ndarray:
        return (2.0 * (math.log(2.0) - u - np.logaddexp(0.0, -2.0 * u))).sum(-1)

    def log_prob(self, obs, raw):
        return self._log_density(raw, self.body(obs), self._log_std()).sum(-1) - self._log_det(raw)

    def act_np(self, obs: np.ndarray, rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
        """``(u, log pi(a|s))`` for a batch of normalized observations (``u`` = the mean with ``rng=None``)."""
        u, logp = self._sample_np(obs, rng)
        if rng is not None:
            logp = logp - self._log_det_np(u) - self._log_half
        return u, logp

    def applied_np(self, raw):
        return self.centre + self.half * np.tanh(raw)

    def raw_from_applied(self, applied):
        x = np.clip((np.asarray(applied, np.float64) - self.centre) / self.half, -self._EDGE, self._EDGE)
        return np.arctanh(x)

    def entropy_terms(self, obs: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """``-log pi(u|s)`` at the reparameterized sample ``u = mu(s) + sigma * eps`` of each row."""
        u = self.body(obs) + self._log_std().exp() * eps
        return -self.log_prob(obs, u)

    def mean_entropy(self, obs: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
        """Differentiable one-sample estimate of the mean entropy over ``obs`` (reparameterized)."""
        mean = self.body(obs)
        eps = torch.randn(mean.shape, generator=gen, dtype=mean.dtype)
        u = mean + self._log_std().exp() * eps
        return -self.log_prob(obs, u).mean()

    def entropy_estimate(self, obs: torch.Tensor, rng: np.random.Generator) -> float:
        with torch.no_grad():
            mean = self.body(obs)
            eps = torch.as_tensor(rng.standard_normal(tuple(mean.shape)), dtype=mean.dtype)
            return float(-self.log_prob(obs, mean + self._log_std().exp() * eps).mean())


class CategoricalPolicy(Policy):
    """Softmax policy over ``n`` discrete actions (used by the grid world)."""

    discrete = True
    kind = "categorical"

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

    def entropy_terms(self, obs: torch.Tensor, eps: torch.Tensor | None = None) -> torch.Tensor:
        p = self.probs(obs)
        return -(p * torch.log(p.clamp_min(1e-12))).sum(-1)

    def mean_entropy(self, obs: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
        """Mean entropy of the action distribution over the rows of ``obs``."""
        return self.entropy_terms(obs).mean()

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


POLICY_KINDS = ("tanh", "gaussian")


def make_policy(obs_space: gym.Space, act_space: gym.Space, hidden: Sequence[int] = (64, 64),
                kind: str = "tanh") -> Policy:
    """The policy family for ``act_space``: categorical for discrete actions; otherwise ``kind``
    (``tanh``: :class:`SquashedGaussianPolicy`, ``gaussian``: :class:`GaussianPolicy`)."""
    if isinstance(act_space, gym.spaces.Discrete):
        return CategoricalPolicy(obs_space.shape[0], int(act_space.n), hidden)
    cls = {"tanh": SquashedGaussianPolicy, "gaussian": GaussianPolicy}.get(kind)
    if cls is None:
        raise ValueError(f"unknown policy {kind!r}: use one of {', '.join(POLICY_KINDS)}")
    return cls(obs_space.shape[0], act_space.shape[0], hidden, low=act_space.low, high=act_space.high)


def action_dim(act_space: gym.Space) -> int:
    """Width of an action as stored in buffers: 1 for discrete, the Box's size otherwise."""
    return 1 if isinstance(act_space, gym.spaces.Discrete) else int(act_space.shape[0])


def default_entropy_target(act_space: gym.Space) -> float:
    """``-|A|`` for continuous actions (SAC's). Discrete: ``0.5 log n`` nats, half the max (the grid world
    names its own, :attr:`ailo.tasks.TaskSpec.entropy_target`)."""
    if isinstance(act_space, gym.spaces.Discrete):
        return 0.5 * math.log(int(act_space.n))
    return -float(act_space.shape[0])


class ValueNet(nn.Module):
    def __init__(self, obs_dim: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.body = mlp(obs_dim, 1, hidden, out_gain=1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(obs).squeeze(-1)
