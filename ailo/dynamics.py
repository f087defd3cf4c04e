"""A learned one-step model of an MDP's dynamics, fit to transitions the learner observed.

``s' = s + std * g(normalize(s), a)``: the net ``g`` predicts the change of the state in units of
a fixed normalizer's scale, from the normalized state and the applied action. It is fit by least
squares on ``(s, a, s')`` triples of the learner's own rollouts, so it needs nothing the learner
does not see. AILO's ``advisor-update=model`` scores the advisor's actions at the expert states
through it (docs/algorithms/ailo.md).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
from torch import nn

from ailo.nets import RunningNorm, fit_regression, mlp

BATCH = 256
"""Rows per Adam step of :meth:`DynamicsModel.fit`."""


class DynamicsModel(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, norm: RunningNorm, hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.net = mlp(obs_dim + act_dim, obs_dim, hidden)
        self.norm = norm

    def inputs(self, s: np.ndarray, a: np.ndarray) -> torch.Tensor:
        x = np.concatenate([self.norm.normalize(np.asarray(s, np.float64)), np.asarray(a, np.float64)], axis=-1)
        return torch.as_tensor(x, dtype=torch.float32)

    def targets(self, s: np.ndarray, s_next: np.ndarray) -> torch.Tensor:
        return torch.as_tensor((np.asarray(s_next, np.float64) - s) / self.norm.std, dtype=torch.float32)

    def fit(self, opt: torch.optim.Optimizer, s: np.ndarray, a: np.ndarray, s_next: np.ndarray, epochs: int,
            rng: np.random.Generator) -> float:
        """``epochs`` passes over the triples in shuffled minibatches of :data:`BATCH` rows; returns
        the mean squared error (in normalized units) of the last pass."""
        losses = fit_regression(self.net, opt, self.inputs(s, a), self.targets(s, s_next), epochs, BATCH, rng)
        return float(np.mean(losses)) if losses else float("nan")

    def predict(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The predicted next observations."""
        with torch.no_grad():
            d = self.net(self.inputs(s, a)).double().numpy()
        return np.asarray(s, np.float64) + d * self.norm.std

    def error(self, s: np.ndarray, a: np.ndarray, s_next: np.ndarray) -> float:
        """Mean squared error of the prediction, in normalized units."""
        with torch.no_grad():
            return float((self.net(self.inputs(s, a)) - self.targets(s, s_next)).pow(2).mean())


__all__ = ["DynamicsModel"]
