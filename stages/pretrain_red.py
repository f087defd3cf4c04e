"""Stage ``pretrain-red``: fit RED on the expert transitions, calibrate lambda, write the noise table."""

from __future__ import annotations

from pathlib import Path

from ailo.checkpoint import atomic_files, write_json
from ailo.config import build
from ailo.demos import load_demos
from ailo.outputs import claim_folder, write_owner
from ailo.red import REDConfig, load_red, noise_table, pretrain_red as fit_red, save_red

RED_FILES = ("red.json", "red.safetensors", "summary.json")


def pretrain_red(demos: str | Path, out: str | Path, force: bool = False, transitions: int | None = None,
                 expert_return: float | None = None, **settings) -> dict:
    """Fit RED on ``demos`` (an ailo file or a Minari dataset: :func:`ailo.demos.load_demos`) with
    :class:`ailo.red.REDConfig` ``settings`` and write it to ``out`` (new, empty, an earlier RED,
    or with ``force`` any folder: only RED's own files are replaced)."""
    cfg = build(REDConfig, {k: v for k, v in settings.items() if v is not None}, what="pretrain-red",
                given=True)
    out = claim_folder(out, "red", force=force)
    d = load_demos(demos, transitions=transitions, expert_return=expert_return)
    red = fit_red(d, cfg)
    table = noise_table(red, d, seed=cfg.seed)
    summary = {"demos": str(demos), "task": d.task, "transitions": len(d), **{k: v for k, v in red.calibration.items()
                                                                              if k != "loss_curve"},
               "noise_table": table}
    with atomic_files(out) as tmp:
        save_red(tmp, red)
        write_json(tmp / "summary.json", summary)
        write_owner(tmp, "red", RED_FILES, task=d.task)
    return summary


def red_check(red: str | Path, demos: str | Path, seed: int = 0, transitions: int | None = None,
              expert_return: float | None = None) -> dict:
    """The noise table of a saved RED on ``demos`` (the same as ``pretrain-red`` printed for them)."""
    d = load_demos(demos, transitions=transitions, expert_return=expert_return)
    model = load_red(red)
    model.check_demos(d, where=f"RED {red}")
    return {"red": str(red), "demos": str(demos), "lambda": model.lam, "noise_table": noise_table(model, d, seed=seed)}
