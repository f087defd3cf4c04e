"""What several stages share: building configs from options, running a trainer with progress, and
writing a run folder (policy, metrics, curve, config, checkpoint)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from ailo.algorithms import build_params
from ailo.checkpoint import write_json
from ailo.config import to_dict
from ailo.demos import library_versions, machine
from ailo.errors import AiloError
from ailo.outputs import claim_folder, finished_run, remove_own, write_owner
from ailo.nets import RunningNorm, make_policy
from ailo.policy_io import save_policy
from ailo.ppo import PPOConfig
from ailo.trainer import TrainConfig, Trainer, read_checkpoint, state_entropy_target


def ppo_config(overrides: dict | None = None, **explicit) -> PPOConfig:
    """A :class:`PPOConfig` from explicit options (None = default) plus ``key=value`` overrides."""
    merged = {k: v for k, v in explicit.items() if v is not None}
    merged.update(overrides or {})
    return build_params(PPOConfig, merged, what="MaxEnt PPO (--ppo)", given=True)


def _fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"


def load_run(folder: str | Path) -> Trainer:
    """The trainer of a run folder written by ``ailo train``, at its last checkpoint, for scripts
    that probe a finished run. The run's resolved settings come from its ``config.json``; a setting
    its version did not have yet takes its ``before`` value (:func:`ailo.config.setting`), as its
    checkpoint does on resume. A config.json written before it held the applied entropy target (``None``)
    takes the target the checkpoint was trained with, so a run made before a task's default changed loads."""
    import json

    from ailo.algorithms import get_algorithm
    from ailo.config import values_before
    from ailo.demos import load_demos
    from ailo.red import load_red

    folder = Path(folder)
    try:
        conf = json.loads((folder / "config.json").read_text())
        train = dict(conf["train"])
        cls = get_algorithm(train["algo"])
        train["ppo"] = {**values_before(PPOConfig), **train["ppo"]}
        train["algo_params"] = {**values_before(cls.Params), **conf["algo_params"]}
        cfg = TrainConfig.from_dict(train)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise AiloError(f"{folder}/config.json is missing or not a run's ({str(e).splitlines()[0][:60]}): pass a "
                        f"run folder written by `ailo train`") from None
    state = read_checkpoint(folder / "checkpoint")                              # read once, used twice
    if state is None:
        raise AiloError(f"{folder}/checkpoint holds no checkpoint: pass a finished run folder")
    if cfg.ppo.entropy_target is None:
        cfg = replace(cfg, ppo=replace(cfg.ppo, entropy_target=state_entropy_target(state, cfg.task, cfg.mismatch)))
    demos = load_demos(conf["demos"], task=cfg.task) if conf.get("demos") else None
    red = load_red(conf["red"]) if conf.get("red") and "red" in cls.requires else None
    trainer = Trainer(cfg, demos=demos, red=red)
    try:
        trainer.load_state_dict(state)
    except BaseException:
        trainer.close()
        raise
    return trainer


#: What a run folder holds (besides the algorithm's extra policies, e.g. ``advisor/``).
RUN_FILES = ("policy", "best_policy", "checkpoint", "curve.csv", "metrics.json", "config.json", "diverged.json",
             "events.out.tfevents.ailo")


def run_training(cfg: TrainConfig, out: str | Path, demos=None, red=None, resume: bool = False, force: bool = False,
                 show_progress: bool = True, meta: dict | None = None) -> dict:
    """Train, then write ``out/{policy.*, metrics.json, curve.csv, config.json, checkpoint/}``.

    ``out`` may be new, empty, or a run folder: continued with ``resume`` (every setting compared
    with the checkpoint's), replaced with ``force``; anything else is refused (:mod:`ailo.outputs`).
    """
    out = claim_folder(out, "run", force=force, keep=resume)
    prev = finished_run(out)
    trainer = Trainer(cfg, demos=demos, red=red)      # every setting is checked before anything is written
    try:
        resumed = False
        if resume:
            resumed = trainer.resume(out / "checkpoint")
        if prev is not None and not resumed:
            if not force:
                hint = "--resume to continue it (same settings), " if prev.get("algo") == cfg.algo else ""
                raise AiloError(f"--out {out} holds a {prev.get('algo', 'training')} run (seed {prev.get('seed', '?')}): "
                                f"pass {hint}--force to replace it, or another --out")
            remove_own(out, RUN_FILES)
        out.mkdir(parents=True, exist_ok=True)
        files = [*RUN_FILES, *trainer.algo.extra_policies()]
        write_owner(out, "run", files, algo=cfg.algo, seed=cfg.seed, task=cfg.task, mismatch=str(trainer.mismatch))
        # the trainer's config: a setting a run leaves to its task (PPO's entropy target) as the number applied
        write_json(out / "config.json", {"train": trainer.cfg.to_dict(), "algo_params": to_dict(trainer.params),
                                         "library_versions": {**library_versions(), **machine()},
                                         **(meta or {})})
        label = f"{cfg.algo} {cfg.task}/{trainer.mismatch}"
        with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.fields[info]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                      disable=not show_progress, transient=False) as bar:
            task = bar.add_task(label, total=cfg.iterations * cfg.ppo.batch_size, completed=trainer.env_steps, info="")
            best = {"ret": None}

            def progress(row: dict) -> None:
                if not math.isnan(row["train_return"]):
                    best["ret"] = row["train_return"]
                info = f"return {_fmt(best['ret'])}"
                if "eval_normalized" in row:
                    info += f" | eval norm {_fmt(row['eval_normalized'])}"
                elif "eval_return" in row:
                    info += f" | eval {_fmt(row['eval_return'])}"
                bar.update(task, completed=row["env_steps"], info=info)

            try:
                metrics = trainer.run(out, progress)
            except AiloError as e:
                if "diverged" in str(e):
                    write_json(out / "diverged.json", {"error": str(e), "iteration": trainer.iteration,
                                                       "env_steps": trainer.env_steps})
                    trainer.write_curve(out / "curve.csv")
                raise
        save_policy(out / "policy", trainer.ppo.policy, trainer.ppo.obs_norm if cfg.ppo.normalize_obs else None,
                    {"task": cfg.task, "mismatch": str(trainer.mismatch), "algo": cfg.algo, "seed": cfg.seed,
                     "env_steps": trainer.env_steps})
        if trainer.algo.true_reward and trainer.best is not None:
            # true-reward runs (experts, the oracle) may select by evaluation return
            best = make_policy(trainer.vec.observation_space, trainer.vec.action_space, cfg.ppo.hidden, cfg.ppo.policy)
            best.load_state_dict(trainer.best["policy"])
            best.sync_numpy()
            best_norm = RunningNorm(trainer.vec.observation_space.shape[0])
            best_norm.load_state_dict(trainer.best["obs_norm"])
            save_policy(out / "best_policy", best, best_norm if cfg.ppo.normalize_obs else None,
                        {"task": cfg.task, "mismatch": str(trainer.mismatch), "algo": cfg.algo, "seed": cfg.seed,
                         "env_steps": trainer.best["env_steps"], "selected_by": "best evaluation return",
                         "eval_return": trainer.best["eval_return"]})
        for name, (pol, norm) in trainer.algo.extra_policies().items():
            save_policy(out / name, pol, norm,
                        {"task": cfg.task, "mismatch": str(trainer.mismatch), "algo": cfg.algo, "role": name})
        write_json(out / "metrics.json", metrics)
        return metrics
    finally:
        trainer.close()
