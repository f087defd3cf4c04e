"""Reward / discriminator networks: one MLP family for AILO and every adversarial baseline.

The AILO paper's family (its Appendix A.2): three hidden layers of 128 tanh units, Adam lr 1e-4,
5 updates per iteration, zero-centred gradient penalty on the real samples (R1, Mescheder et al.
2018). Which inputs a net
sees is a configuration (the ``imitation`` library's ``use_state`` / ``use_action`` /
``use_next_state`` flags), not a class: GAIfO's ``D(s, s')``, VAIL's and AILO's state classifier
``D(s)`` and AILO's ``f_omega(s, a)`` are all :class:`Discriminator`.

Convention: the net outputs a logit; ``sigmoid(logit)`` is the probability of "real" (expert,
advisor or buffer). The learner's reward is increasing in the logit; its form is a parameter:

* ``gail``: ``-log(1 - D) = softplus(logit)`` (> 0: every step survived pays),
* ``airl``: ``log D - log(1 - D) = logit`` (signed),
* ``logd``: ``log D = -softplus(-logit)`` (< 0: every step costs).

On tasks that end when the agent falls (Hopper, Walker, Ant, Humanoid) the sign decides whether
ending an episode early is paid or punished; docs/reward-forms.md has the measurements.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ailo.nets import RunningNorm, mlp

REWARD_FORMS = ("gail", "airl", "logd")


def reward_from_logits(logit: torch.Tensor, form: str = "gail") -> torch.Tensor:
    if form == "gail":
        return F.softplus(logit)
    if form == "airl":
        return logit
    if form == "logd":
        return -F.softplus(-logit)
    raise ValueError(f"unknown reward form {form!r}: use one of {', '.join(REWARD_FORMS)}")


class Discriminator(nn.Module):
    """An MLP on a chosen subset of ``(s, a, s')``; states are normalized by a fixed normalizer."""

    def __init__(self, obs_dim: int, act_dim: int, norm: RunningNorm, *, use_state: bool = True,
                 use_action: bool = False, use_next_state: bool = False, hidden: Sequence[int] = (128, 128, 128),
                 n_actions: int | None = None, out_dim: int = 1):
        super().__init__()
        self.use_state, self.use_action, self.use_next_state = use_state, use_action, use_next_state
        self.norm = norm
        self.n_actions = n_actions
        a_width = (n_actions or act_dim) if use_action else 0
        self.obs_dim, self.a_width = obs_dim, a_width
        self.in_dim = obs_dim * (int(use_state) + int(use_next_state)) + a_width
        self.body = mlp(self.in_dim, out_dim, hidden)

    def features(self, s=None, a=None, s_next=None) -> torch.Tensor:
        """Build the (float32) input tensor from NumPy arrays of raw states and actions."""
        parts = []
        if self.use_state:
            parts.append(self.norm.normalize(np.asarray(s, np.float64)))
        if self.use_action:
            a = np.asarray(a)
            if self.n_actions:
                a = np.eye(self.n_actions)[a.reshape(-1).astype(np.int64)]
            parts.append(a.reshape(len(a), -1).astype(np.float64))
        if self.use_next_state:
            parts.append(self.norm.normalize(np.asarray(s_next, np.float64)))
        return torch.as_tensor(np.concatenate(parts, axis=-1), dtype=torch.float32)

    def input_weights(self, state: float = 1.0, action: float = 1.0, next_state: float = 1.0) -> torch.Tensor:
        """One weight per input column of :meth:`features`, by the part of ``(s, a, s')`` it holds."""
        parts = []
        if self.use_state:
            parts.append(torch.full((self.obs_dim,), float(state)))
        if self.use_action:
            parts.append(torch.full((self.a_width,), float(action)))
        if self.use_next_state:
            parts.append(torch.full((self.obs_dim,), float(next_state)))
        return torch.cat(parts)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x).squeeze(-1)

    def logits(self, s=None, a=None, s_next=None) -> np.ndarray:
        with torch.no_grad():
            return self(self.features(s, a, s_next)).double().numpy()


@dataclass
class DiscStats:
    loss: float
    acc_real: float
    acc_fake: float
    grad_penalty: float


def r1_penalty(logit_fn, x_real: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """Zero-centred gradient penalty ``E ||grad_x logit(x_real)||^2`` (R1); ``weights``, one per
    input column, scale each column's squared gradient (``None``: all 1)."""
    x = x_real.detach().requires_grad_(True)
    out = logit_fn(x)
    (grad,) = torch.autograd.grad(out.sum(), x, create_graph=True)
    sq = grad.pow(2) if weights is None else grad.pow(2) * weights
    return sq.sum(-1).mean()


def train_classifier(net: nn.Module, opt: torch.optim.Optimizer, x_real: torch.Tensor, x_fake: torch.Tensor,
                     updates: int, batch: int, gp_coef: float, rng: np.random.Generator,
                     logit_fn=None, extra_loss=None, gp_weights: torch.Tensor | None = None) -> DiscStats:
    """``updates`` Adam steps of logistic regression, real=1 vs fake=0, balanced minibatches.

    Loss: ``BCE(real, 1) + BCE(fake, 0) + gp_coef / 2 * R1(real)`` (+ ``extra_loss(x_real, x_fake)``
    for e.g. VAIL's bottleneck); ``gp_weights`` weighs R1 per input column (:func:`r1_penalty`).
    Minibatches draw ``batch`` rows of each class with replacement, so the 50 expert rows and the
    thousands of learner rows weigh the same (the density-ratio trick needs balanced classes).
    """
    logit_fn = logit_fn or net
    totals = np.zeros(4)
    for _ in range(updates):
        xr = x_real[torch.as_tensor(rng.integers(0, len(x_real), batch))]
        xf = x_fake[torch.as_tensor(rng.integers(0, len(x_fake), batch))]
        lr_, lf_ = logit_fn(xr), logit_fn(xf)
        loss = F.softplus(-lr_).mean() + F.softplus(lf_).mean()
        gp = r1_penalty(logit_fn, xr, gp_weights) if gp_coef > 0 else torch.zeros(())
        total = loss + 0.5 * gp_coef * gp
        if extra_loss is not None:
            total = total + extra_loss(xr, xf)
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        with torch.no_grad():
            totals += [float(loss), float((lr_ > 0).float().mean()), float((lf_ < 0).float().mean()), float(gp)]
    totals /= max(updates, 1)
    return DiscStats(*totals)
