import numpy as np
import pytest
import torch

from ailo.dynamics import DynamicsModel
from ailo.nets import RunningNorm

_SYSTEM = np.random.default_rng(1)
A, B = _SYSTEM.standard_normal((4, 4)) * 0.3, _SYSTEM.standard_normal((4, 2))


def _triples(n, seed):
    """``s' = s + 0.1 (A s + B a)``, with state scales unlike the normalizer's unit."""
    rng = np.random.default_rng(seed)
    s = rng.standard_normal((n, 4)) * np.array([1.0, 5.0, 0.2, 2.0])
    a = rng.uniform(-1, 1, (n, 2))
    return s, a, s + 0.1 * (s @ A.T + a @ B.T)


def test_dynamics_model_learns_a_linear_system_in_normalized_units():
    torch.manual_seed(0)
    s, a, s2 = _triples(4096, seed=0)
    norm = RunningNorm(4)
    norm.update(s)
    model = DynamicsModel(4, 2, norm, hidden=(64, 64))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    before = model.error(s, a, s2)
    rng = np.random.default_rng(0)
    for _ in range(30):
        loss = model.fit(opt, s, a, s2, epochs=1, rng=rng)
    assert loss < before / 50, (before, loss)
    # held-out triples of the same system: close in every column's own scale
    s_t, a_t, s2_t = _triples(512, seed=2)
    pred = model.predict(s_t, a_t)
    assert pred.shape == s2_t.shape
    assert np.abs((pred - s2_t) / norm.std).mean() < 0.05
    assert model.error(s_t, a_t, s2_t) == pytest.approx(float((((pred - s2_t) / norm.std) ** 2).mean()), rel=1e-3)
