import numpy as np
import pytest

from ailo.demos import Demos
from ailo.red import REDConfig, load_red, noise_table, pretrain_red, save_red


def _demos(n=50, dim=6, seed=0):
    """Transitions of a smooth linear system, like states along a gait."""
    rng = np.random.default_rng(seed)
    A = np.eye(dim) + 0.1 * rng.standard_normal((dim, dim))
    s = rng.standard_normal((n, dim))
    return Demos((s).astype(np.float32), (s @ A.T).astype(np.float32), "hopper", "Hopper-v5", "none", 100.0, 1.0, 1, 0)


@pytest.fixture(scope="module")
def fitted():
    d = _demos()
    return d, pretrain_red(d, REDConfig(epochs=600, folds=3, ensemble=2))


def test_scores_near_one_on_training_pairs_and_fall_monotonically_with_noise(fitted):
    d, red = fitted
    rows = noise_table(red, d, repeats=5)
    scores = [r["mean_r_red"] for r in rows]
    assert scores[0] > 0.9
    assert all(a > b for a, b in zip(scores, scores[1:])), scores
    assert scores[-1] < 0.5


def test_lambda_rule_puts_heldout_pairs_at_one_half(fitted):
    _, red = fitted
    cal = red.calibration
    assert red.lam == pytest.approx(np.log(2) / cal["heldout_error_median"])
    assert cal["train_error_mean"] < cal["heldout_error_median"]


def test_save_load_round_trip(tmp_path, fitted):
    d, red = fitted
    save_red(tmp_path / "red", red)
    back = load_red(tmp_path / "red")
    np.testing.assert_allclose(back.score(d.observations, d.next_observations),
                               red.score(d.observations, d.next_observations), rtol=1e-6)
