"""Stage ``pretrain-red``: fit RED on the expert transitions, calibrate lambda, write the noise table."""

from __future__ import annotations

from pathlib import Path

from ailo.checkpoint import atomic_dir, write_json
from ailo.demos import read_demos
from ailo.red import REDConfig, load_red, noise_table, pretrain_red as fit_red, save_red


def pretrain_red(demos: str | Path, out: str | Path, epochs: int = 3000, lr: float = 1e-3, out_dim: int = 64,
                 folds: int = 5, ensemble: int = 5, seed: int = 0) -> dict:
    d = read_demos(demos)
    red = fit_red(d, REDConfig(epochs=epochs, lr=lr, out_dim=out_dim, folds=folds, ensemble=ensemble, seed=seed))
    table = noise_table(red, d, seed=seed)
    summary = {"demos": str(demos), "task": d.task, "transitions": len(d), **{k: v for k, v in red.calibration.items()
                                                                              if k != "loss_curve"},
               "noise_table": table}
    with atomic_dir(out) as tmp:
        save_red(tmp, red)
        write_json(tmp / "summary.json", summary)
    return summary


def red_check(red: str | Path, demos: str | Path, seed: int = 0) -> dict:
    d = read_demos(demos)
    model = load_red(red)
    d.check_task(d.task, model.obs_dim)
    return {"red": str(red), "demos": str(demos), "lambda": model.lam, "noise_table": noise_table(model, d, seed=seed)}
