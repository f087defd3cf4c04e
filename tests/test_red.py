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


def test_heldout_lambda_rule_puts_heldout_pairs_at_one_half():
    red = pretrain_red(_demos(), REDConfig(epochs=600, folds=3, ensemble=2, calibration="heldout"))
    cal = red.calibration
    assert red.lam == pytest.approx(np.log(2) / cal["heldout_error_median"])
    assert cal["train_error_mean"] < cal["heldout_error_median"]


def test_a_noise_curve_target_is_refused_with_the_heldout_rule_which_does_not_read_it():
    from ailo.config import build
    from ailo.errors import AiloError
    with pytest.raises(AiloError, match=r"^setting target-scores=0.8,0.4,0.1 is not read without "
                                        r"calibration=noise-curve: drop it"):
        build(REDConfig, {"calibration": "heldout", "target-scores": "0.8,0.4,0.1"})
    assert build(REDConfig, {"target-scores": "0.8,0.4,0.1"}).target_scores == (0.8, 0.4, 0.1)
    assert build(REDConfig, {"calibration": "heldout"}).target_levels == REDConfig().target_levels
    default = ",".join(map(str, REDConfig().target_scores))
    with pytest.raises(AiloError, match=rf"^setting target-scores={default} is not read without "):
        build(REDConfig, {"calibration": "heldout", "target-scores": default}, given=True)   # named at its default


def _manifold_demos(n=50, dim=11, seed=0):
    """A gait-like manifold: states on a closed curve in ``dim`` dimensions, s' a small step along it."""
    rng = np.random.default_rng(seed)
    basis = rng.standard_normal((4, dim))
    phase = rng.uniform(0, 2 * np.pi, n)

    def curve(p):
        return np.stack([np.sin(p), np.cos(p), np.sin(2 * p), np.cos(3 * p)], -1) @ basis

    return Demos(curve(phase).astype(np.float32), curve(phase + 0.2).astype(np.float32), "hopper", "Hopper-v5",
                 "none", 100.0, 1.0, 1, 0)


def test_noise_curve_calibration_falls_like_the_target_on_a_manifold():
    d = _manifold_demos()
    cfg = REDConfig(epochs=1000, folds=2, ensemble=3)
    red = pretrain_red(d, cfg)
    table = {r["noise_to_signal"]: r["mean_r_red"] for r in noise_table(red, d, repeats=10, seed=3)}
    assert table[0.0] > 0.9
    for ns, target in zip(cfg.target_levels, cfg.target_scores):   # fresh noise draws, not the fit's
        assert table[ns] == pytest.approx(target, abs=0.12), table
    assert table[2.0] < table[1.0] < table[0.5] < table[0.2] < table[0.0]
    assert table[2.0] > 1e-4                                       # still a gradient two stds away


def test_save_load_round_trip(tmp_path, fitted):
    d, red = fitted
    save_red(tmp_path / "red", red)
    back = load_red(tmp_path / "red")
    np.testing.assert_allclose(back.score(d.observations, d.next_observations),
                               red.score(d.observations, d.next_observations), rtol=1e-6)
