"""RED: support estimation by random expert distillation (Wang et al. 2019), on ``(s, s')`` pairs.

A fixed random network ``f~`` and a trained predictor ``f_theta`` (an ensemble of such pairs, errors
averaged; ``REDConfig.ensemble``) both map the normalized pair
``[s, s']`` to ``R^K``; the predictor is fit to ``f~`` on the expert transitions only, and

    r_RED(s, s') = exp(-lambda * ||f_theta(s, s') - f~(s, s')||^2)       (paper Section 2.2)

is close to 1 on the expert's support and falls off away from it. After pretraining the model is
frozen.

The scale ``lambda`` is fitted to a *noise curve* (``REDConfig.calibration = "noise-curve"``, the
default). Perturb the expert pairs' ``s'`` by Gaussian noise whose std is ``N/S`` times each state
dimension's std over the demonstrations, for N/S in ``target_levels``; ``lambda`` is the value at
which the mean scores of the perturbed pairs come closest (least squares in logit space) to
``target_scores``: by default 0.75, 0.35 and 0.08 at N/S 0.2, 0.5 and 1, the middle of the two
rows of the AILO paper's Table 1. In words: a transition half a state-std away from the expert's
support scores about a third, one std away under a tenth, so a learner far from the support still
gets a graded signal instead of ``exp(-large)``. The rule uses only the demonstrations and has no
per-task constant. ``calibration = "heldout"`` is the alternative: ``lambda = ln 2 / median`` of
the prediction errors of held-out expert pairs (a ``folds``-fold split), so an unseen expert
transition scores 1/2; with 50 pairs the predictor memorizes them and this scale is far sharper
than the paper's. Either way the held-out errors are reported.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ailo.checkpoint import load_state, save_state
from ailo.config import check, setting
from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.nets import RunningNorm, mlp

NOISE_LEVELS = (0.0, 0.2, 0.5, 1.0, 2.0)
CALIBRATIONS = ("noise-curve", "heldout")
#: Fewest distinct transitions RED is fit on (the grid world's expert makes 5).
MIN_TRANSITIONS = 5
_NOISE_CURVE = (lambda c: c.calibration == "noise-curve", "calibration=noise-curve")


@dataclass
class REDConfig:
    """Pretraining settings of RED."""

    out_dim: int = setting(64, "K, the width of the random features.", min=1)
    hidden: tuple = setting((128, 128), "Hidden layers (tanh) of both networks.", min=1)
    epochs: int = setting(3000, "Full-batch Adam steps on the expert pairs.", min=1)
    lr: float = setting(1e-3, "Adam learning rate of the predictor.", min=0.0, min_exclusive=True)
    folds: int = setting(5, "Folds of the held-out split (lambda with calibration=heldout; reported either way).",
                         min=2)
    ensemble: int = setting(5, "Independent (random target, predictor) pairs whose errors are averaged.", min=1)
    seed: int = setting(0, "Seed of the networks, the folds and the calibration noise.", min=0)
    calibration: str = setting("noise-curve", "How lambda is chosen: noise-curve (fitted to target scores of "
                                              "noise-perturbed expert pairs) or heldout (ln 2 / median held-out "
                                              "error).", choices=CALIBRATIONS)
    target_levels: tuple = setting((0.2, 0.5, 1.0), "N/S levels of the noise-curve fit.", min=0.0,
                                   min_exclusive=True, only=_NOISE_CURVE)
    target_scores: tuple = setting((0.75, 0.35, 0.08), "Mean scores the noise-curve fit aims for at target-levels.",
                                   min=0.0, min_exclusive=True, max=0.999999, only=_NOISE_CURVE)

    def __post_init__(self) -> None:
        check(self)
        if len(self.target_levels) != len(self.target_scores):
            raise AiloError("target-levels and target-scores must have the same length")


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
        self.task: str | None = None
        """The task (and env id) of the demonstrations RED was fit on."""
        self.env_id: str | None = None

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

    def digest(self) -> str:
        """SHA-256 of the networks, lambda and normalizer: what a run scored with it depends on."""
        import hashlib

        h = hashlib.sha256()
        for module in (self.target, self.predictor):
            for k, v in sorted(module.state_dict().items()):
                h.update(k.encode())
                h.update(v.detach().contiguous().numpy().tobytes())
        h.update(np.asarray([self.lam], np.float64).tobytes())
        h.update(self.norm.mean.tobytes())
        h.update(self.norm.var.tobytes())
        return h.hexdigest()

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
        cfg["target_levels"], cfg["target_scores"] = list(self.cfg.target_levels), list(self.cfg.target_scores)
        return {"obs_dim": self.obs_dim, "task": self.task, "env_id": self.env_id, "config": cfg, "lambda": self.lam,
                "norm": self.norm.state_dict(),
                "target": self.target.state_dict(), "predictor": self.predictor.state_dict(),
                "calibration": self.calibration}

    @staticmethod
    def from_state(state: dict) -> "RED":
        cfg = dict(state["config"])
        for key in ("hidden", "target_levels", "target_scores"):
            if key in cfg:
                cfg[key] = tuple(cfg[key])
        norm = RunningNorm(int(state["obs_dim"]))
        norm.load_state_dict(state["norm"])
        red = RED(int(state["obs_dim"]), REDConfig(**cfg), norm, seed=0)
        red.target.load_state_dict(state["target"])
        red.predictor.load_state_dict(state["predictor"])
        red.lam = float(state["lambda"])
        red.calibration = state.get("calibration", {})
        red.task, red.env_id = state.get("task"), state.get("env_id")
        return red

    def check_demos(self, demos: Demos, where: str = "RED") -> None:
        """Fail unless this RED was fit on demonstrations of ``demos``' task and observation width."""
        if self.task is not None and (self.task, self.env_id) != (demos.task, demos.env_id):
            raise AiloError(f"{where} was fit on {self.task} ({self.env_id}) demonstrations, not {demos.task} "
                            f"({demos.env_id}): pretrain RED on demonstrations of this task")
        if self.obs_dim != demos.obs_dim:
            raise AiloError(f"{where} reads observations of width {self.obs_dim}, the demonstrations have "
                            f"{demos.obs_dim}: pretrain RED on these demonstrations")


def _noisy_errors(red: RED, s: np.ndarray, s2: np.ndarray, levels, repeats: int, seed: int) -> list[np.ndarray]:
    """Prediction errors of the expert pairs with ``s'`` perturbed at each N/S level (``repeats`` draws)."""
    std = np.concatenate([s, s2]).std(0)
    rng = np.random.default_rng(seed)
    return [np.concatenate([red.errors(s, s2 + rng.standard_normal(s2.shape) * ns * std) for _ in range(repeats)])
            for ns in levels]


def fit_lambda(errors: list[np.ndarray], targets) -> float:
    """The ``lambda`` whose mean scores ``mean(exp(-lambda * e))`` over each array of ``errors`` are
    closest to ``targets`` in logit space (a 1-D search over log lambda)."""
    t = np.asarray(targets, np.float64)
    logit_t = np.log(t) - np.log1p(-t)

    def loss(log_lam: float) -> float:
        sc = np.array([np.mean(np.exp(-np.exp(log_lam) * e)) for e in errors]).clip(1e-12, 1 - 1e-12)
        return float(np.sum((np.log(sc) - np.log1p(-sc) - logit_t) ** 2))

    scale = float(np.median(np.concatenate(errors)))
    centre = -np.log(scale)
    grid = centre + np.linspace(-12.0, 12.0, 241)
    best = grid[int(np.argmin([loss(g) for g in grid]))]
    lo, hi = best - 0.1, best + 0.1
    for _ in range(60):                      # golden-section refinement inside the best grid cell
        m1, m2 = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        if loss(m1) <= loss(m2):
            hi = m2
        else:
            lo = m1
    return float(np.exp((lo + hi) / 2))


def pretrain_red(demos: Demos, cfg: REDConfig | None = None) -> RED:
    """Pretrain RED on ``demos`` and calibrate lambda by the rule of the module docstring."""
    cfg = cfg or REDConfig()
    demos.check_distinct(MIN_TRANSITIONS)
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
    red.task, red.env_id = demos.task, demos.env_id
    curve = red.fit(s, s2)
    median = float(np.median(held_out))
    if not math.isfinite(median) or median <= 0:
        raise AiloError("RED calibration failed (held-out error is zero or not finite): the demonstrations may "
                        "hold duplicate transitions; collect more distinct ones")
    calib: dict = {"calibration": cfg.calibration}
    if cfg.calibration == "heldout":
        red.lam = math.log(2.0) / median
        calib["rule"] = "lambda = ln 2 / median held-out error (k-fold over the demonstrations)"
    else:
        # independent noise draws (not those of the reported noise table) for the fit
        errs = _noisy_errors(red, s, s2, cfg.target_levels, repeats=20, seed=cfg.seed + 7919)
        red.lam = fit_lambda(errs, cfg.target_scores)
        calib["rule"] = "lambda fitted to target mean scores of noise-perturbed expert pairs"
        calib["target"] = {f"{ns:g}": float(t) for ns, t in zip(cfg.target_levels, cfg.target_scores)}
        calib["fitted"] = {f"{ns:g}": float(np.mean(np.exp(-red.lam * e))) for ns, e in zip(cfg.target_levels, errs)}
    if not math.isfinite(red.lam) or red.lam <= 0:
        raise AiloError("RED calibration failed (lambda is not a positive number): the demonstrations may hold "
                        "duplicate transitions; collect more distinct ones")
    train_err = red.errors(s, s2)
    red.calibration = {
        **calib,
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
    except (KeyError, RuntimeError, TypeError, ValueError) as e:
        raise AiloError(f"{folder}: RED does not match this ailo ({str(e).splitlines()[0][:80]}): "
                        f"re-run `ailo pretrain-red`") from None
