"""RED: support estimation by random expert distillation (Wang et al. 2019), on ``(s, s')`` pairs.

A fixed random network ``f~`` and a trained predictor ``f_theta`` (an ensemble of such pairs, errors
averaged; ``REDConfig.ensemble``) both map the normalized pair
``[s, s']`` to ``R^K``; the predictor is fit to ``f~`` on the expert transitions only, and

    r_RED(s, s') = exp(-lambda * ||f_theta(s, s') - f~(s, s')||^2)       (paper Section 2.2)

is close to 1 on the expert's support and falls off away from it. After pretraining the model is
frozen.

lambda rule (SPEC leaves it open; this is the decision): ``lambda = ln 2 / median(e_heldout)``,
where ``e_heldout`` are the prediction errors of expert transitions that the predictor did *not*
see, from a ``folds``-fold split of the demonstrations (each fold's predictor is trained exactly
like the final one). In words: an unseen transition drawn from the expert's own distribution scores
1/2 on average, training transitions score near 1, and transitions farther from the support than
the expert's own spread score below 1/2. The rule needs no per-task constant.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ailo.checkpoint import load_state, save_state
from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.nets import RunningNorm, mlp

NOISE_LEVELS = (0.0, 0.2, 0.5, 1.0, 2.0)


@dataclass
class REDConfig:
    """Pretraining settings of RED."""

    out_dim: int = 64
    """K, the width of the random features."""
    hidden: tuple = (128, 128)
    """Hidden layers (tanh) of both networks."""
    epochs: int = 3000
    """Full-batch Adam steps on the expert pairs."""
    lr: float = 1e-3
    folds: int = 5
    """Folds of the held-out split that calibrates lambda."""
    ensemble: int = 5
    """Independent (random target, predictor) pairs whose errors are averaged: one random target
    fit on 50 points ranks far-off transitions with a large seed-to-seed variance; the mean of a
    few does not."""
    seed: int = 0


class RED:
    """Frozen random network, trained predictor, the demonstrations' state normalizer and lambda."""

    def __init__(self, obs_dim: int, cfg: REDConfig, norm: RunningNorm, seed: int):
        self.obs_dim, self.cfg, self.norm = obs_dim, cfg, norm
        gen_state = torch.get_rng_state()
        torch.manual_seed(seed)
        m = max(1, int(cfg.ensemble))
        self.target = nn.ModuleList([mlp(2 * obs_dim, cfg.out_dim, cfg.hidden, out_gain=math.sqrt(2)) for _ in range(m)])
        self.predictor = nn.ModuleList([mlp(2 * obs_dim, cfg.out_dim, cfg.hidden) for _ in range(m)])
        torch.set_rng_state(gen_state)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.lam = 1.0
        self.calibration: dict = {}

    def inputs(self, s: np.ndarray, s_next: np.ndarray) -> torch.Tensor:
        x = np.concatenate([self.norm.normalize(np.asarray(s, np.float64)),
                            self.norm.normalize(np.asarray(s_next, np.float64))], axis=-1)
        return torch.as_tensor(x, dtype=torch.float32)

    def _error(self, x: torch.Tensor) -> torch.Tensor:
        """``||f_theta - f~||^2`` per row, averaged over the ensemble."""
        return torch.stack([(p(x) - t(x)).pow(2).sum(-1) for p, t in zip(self.predictor, self.target)]).mean(0)

    def errors(self, s: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """``||f_theta - f~||^2`` per pair (ensemble mean)."""
        with torch.no_grad():
            return self._error(self.inputs(s, s_next)).double().numpy()

    def score(self, s: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """``r_RED(s, s')`` in (0, 1]."""
        return np.exp(-self.lam * self.errors(s, s_next))

    def fit(self, s: np.ndarray, s_next: np.ndarray) -> list[float]:
        """Train the predictor on expert pairs; returns the loss curve (every 100 steps)."""
        x = self.inputs(s, s_next)
        opt = torch.optim.Adam(self.predictor.parameters(), lr=self.cfg.lr)
        curve = []
        for step in range(self.cfg.epochs):
            loss = self._error(x).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if step % 100 == 0 or step == self.cfg.epochs - 1:
                curve.append(float(loss.detach()))
        return curve

    def state_dict(self) -> dict:
        cfg = asdict(self.cfg)
        cfg["hidden"] = list(self.cfg.hidden)
        return {"obs_dim": self.obs_dim, "config": cfg, "lambda": self.lam, "norm": self.norm.state_dict(),
                "target": self.target.state_dict(), "predictor": self.predictor.state_dict(),
                "calibration": self.calibration}

    @staticmethod
    def from_state(state: dict) -> "RED":
        cfg = dict(state["config"])
        cfg["hidden"] = tuple(cfg["hidden"])
        norm = RunningNorm(int(state["obs_dim"]))
        norm.load_state_dict(state["norm"])
        red = RED(int(state["obs_dim"]), REDConfig(**cfg), norm, seed=0)
        red.target.load_state_dict(state["target"])
        red.predictor.load_state_dict(state["predictor"])
        red.lam = float(state["lambda"])
        red.calibration = state.get("calibration", {})
        return red


def pretrain_red(demos: Demos, cfg: REDConfig | None = None) -> RED:
    """Pretrain RED on ``demos`` and calibrate lambda by the held-out rule of the module docstring."""
    cfg = cfg or REDConfig()
    s = demos.observations.astype(np.float64)
    s2 = demos.next_observations.astype(np.float64)
    n = len(s)
    norm = demos.state_normalizer()
    rng = np.random.default_rng(cfg.seed)
    folds = max(2, min(cfg.folds, n))
    order = rng.permutation(n)
    held_out = np.empty(n)
    for k in range(folds):
        test = order[k::folds]
        train = np.setdiff1d(order, test)
        red_k = RED(demos.obs_dim, cfg, norm, seed=cfg.seed)
        red_k.fit(s[train], s2[train])
        held_out[test] = red_k.errors(s[test], s2[test])
    red = RED(demos.obs_dim, cfg, norm, seed=cfg.seed)
    curve = red.fit(s, s2)
    median = float(np.median(held_out))
    if not math.isfinite(median) or median <= 0:
        raise AiloError("RED calibration failed (held-out error is zero or not finite): the demonstrations may "
                        "hold duplicate transitions; collect more distinct ones")
    red.lam = math.log(2.0) / median
    train_err = red.errors(s, s2)
    red.calibration = {
        "rule": "lambda = ln 2 / median held-out error (k-fold over the demonstrations)",
        "folds": folds, "heldout_error_median": median, "heldout_error_mean": float(held_out.mean()),
        "train_error_mean": float(train_err.mean()), "lambda": red.lam, "loss_curve": curve,
        "train_score_mean": float(np.exp(-red.lam * train_err).mean()),
        "heldout_score_mean": float(np.exp(-red.lam * held_out).mean()),
    }
    return red


def noise_table(red: RED, demos: Demos, levels=NOISE_LEVELS, repeats: int = 20, seed: int = 0) -> list[dict]:
    """Mean ``r_RED(s, s' + eta)`` for ``eta ~ N(0, (N/S * std_state)^2)`` (paper Table 1)."""
    s = demos.observations.astype(np.float64)
    s2 = demos.next_observations.astype(np.float64)
    std = np.concatenate([s, s2]).std(0)
    rng = np.random.default_rng(seed)
    rows = []
    for ns in levels:
        scores = [red.score(s, s2 + rng.standard_normal(s2.shape) * ns * std).mean() for _ in range(repeats)]
        rows.append({"noise_to_signal": float(ns), "mean_r_red": float(np.mean(scores))})
    return rows


def save_red(folder: str | Path, red: RED) -> None:
    save_state(folder, "red", red.state_dict(), kind="red")


def load_red(folder: str | Path) -> RED:
    folder = Path(folder)
    if not folder.is_dir():
        raise AiloError(f"RED folder {folder} does not exist: run `ailo pretrain-red --out {folder}` first")
    state = load_state(folder, "red", kind="red")
    try:
        return RED.from_state(state)
    except (KeyError, RuntimeError, TypeError) as e:
        raise AiloError(f"{folder}: RED does not match this ailo ({str(e).splitlines()[0][:80]}): "
                        f"re-run `ailo pretrain-red`") from None
