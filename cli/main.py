"""``ailo``: the typer app. Parses options and calls one stage; no algorithm code here.

Defaults, bounds and help of every training and RED setting come from their config classes
(:mod:`ailo.config`), so the command line, the stages, ``params.yaml`` and the benchmark share one
definition. Every :class:`ailo.errors.AiloError` (and a bad option) ends as one line on stderr and
exit code 2.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path
from typing import List, Optional

os.environ.setdefault("MUJOCO_GL", "egl")

import typer  # noqa: E402

from ailo.config import help_of  # noqa: E402
from ailo.ppo import PPOConfig  # noqa: E402
from ailo.red import REDConfig  # noqa: E402
from ailo.trainer import TrainConfig  # noqa: E402

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Imitation learning from observations under transition-model disparity.")

PPO_HELP = ("Any MaxEnt PPO setting as KEY=VALUE (e.g. normalize-reward=false); repeatable; `ailo settings ppo` "
            "lists them.")
PARAM_HELP = ("An algorithm setting as KEY=VALUE, or ALGO.KEY=VALUE to apply it to ALGO only; repeatable; "
              "`ailo settings ALGO` lists them.")
FORCE_HELP = "Write into an --out that ailo did not write, or replace another run there (only ailo's own files)."
DEMOS_HELP = "Expert demonstrations: an ailo .h5 file, or a Minari dataset (its id or folder; pip install 'ailo[minari]')."


def _transitions():
    return typer.Option(None, help="Minari only: transitions to draw from the dataset's episodes [default: the "
                                   "task's, 50; 1000 for humanoid].", show_default=False)


def _expert_return():
    return typer.Option(None, help="Minari only: the expert return to normalize by [default: the dataset's mean "
                                   "episode return].", show_default=False)


def fail(msg: str) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def user_errors(fn):
    """Turn library errors into one line + exit 2 (no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from ailo.errors import AiloError

        try:
            return fn(*args, **kwargs)
        except AiloError as e:
            fail(str(e).splitlines()[0] if str(e) else type(e).__name__)
        except KeyboardInterrupt:
            typer.echo("interrupted: the last checkpoint is kept; rerun with --resume to continue", err=True)
            raise typer.Exit(130)

    return wrapper


def parse_pairs(pairs: Optional[List[str]], what: str) -> dict:
    out = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            fail(f"--{what} {item!r} is not KEY=VALUE: write e.g. --{what} lr=3e-4")
        if key.strip() in out:
            fail(f"--{what} {key.strip()!r} is given twice: give it once")
        out[key.strip()] = value.strip()
    return out


def _torch_threads(threads: int) -> None:
    if threads < 1:
        fail(f"--threads is {threads}: it must be at least 1")
    import torch

    torch.set_num_threads(threads)


def _print_json(obj) -> None:
    typer.echo(json.dumps(obj, indent=2, default=str))


def _ppo_overrides(ppo: Optional[List[str]], **explicit) -> dict:
    d = parse_pairs(ppo, "ppo")
    for k, v in explicit.items():
        if v is not None:
            if k.replace("_", "-") in d or k in d:
                fail(f"--{k.replace('_', '-')} is given twice (also as --ppo): give it once")
            d[k] = v
    return d


def _ppo(name: str):
    return typer.Option(None, help=help_of(PPOConfig, name), show_default=False)


def _run(name: str):
    return typer.Option(None, help=help_of(TrainConfig, name), show_default=False)


def _red(name: str):
    return typer.Option(None, help=help_of(REDConfig, name), show_default=False)


@app.command()
@user_errors
def describe(task: str = typer.Option(..., help="hopper, halfcheetah, walker, ant, humanoid or grid."),
             mismatch: str = typer.Option("none", help="none, heavy[:k], light[:k], drag[:k], or a '+' composition.")):
    """Print, as JSON, the physical parameters a mismatch touches in the e-MDP and the l-MDP."""
    from ailo.tasks import describe as describe_fn

    _print_json(describe_fn(task, mismatch))


@app.command()
@user_errors
def settings(what: str = typer.Argument(..., help="ppo, red, train, or an algorithm (ailo, gaifo, vail, i2l, bco, "
                                                      "rl).")):
    """List the settings of PPO (--ppo), RED's pretraining, a run (train) or an algorithm (--param),
    each with its default and meaning."""
    from ailo.algorithms import algorithm_names, get_algorithm
    from ailo.config import settings_table
    from ailo.errors import AiloError

    fixed = {"ppo": PPOConfig, "red": REDConfig, "train": TrainConfig}
    if what not in fixed and what not in algorithm_names():
        raise AiloError(f"unknown settings {what!r}: use ppo, red, train or one of {', '.join(algorithm_names())}")
    rows = settings_table(fixed[what] if what in fixed else get_algorithm(what).Params)
    if not rows:
        typer.echo(f"{what} has no settings of its own")
        return
    width = max(len(k) for k, _, _ in rows)
    for key, default, text in rows:
        typer.echo(f"{key:<{width}}  {default}\n{'':<{width}}  {text}")


@app.command("train-expert")
@user_errors
def train_expert(task: str = typer.Option(..., help="Task to train the expert on."),
                 out: Path = typer.Option(..., help="Output folder (policy, best_policy, metrics, curve, checkpoint)."),
                 steps: Optional[int] = _run("steps"), seed: Optional[int] = _run("seed"),
                 mismatch: str = typer.Option("none", help="MDP the expert acts in (the e-MDP)."),
                 n_envs: Optional[int] = _ppo("n_envs"), n_steps: Optional[int] = _ppo("n_steps"),
                 minibatch: Optional[int] = _ppo("minibatch"), epochs: Optional[int] = _ppo("epochs"),
                 lr: Optional[float] = _ppo("lr"),
                 ppo: Optional[List[str]] = typer.Option(None, help=PPO_HELP),
                 eval_every: Optional[int] = _run("eval_every"),
                 eval_episodes: int = typer.Option(10, help="Episodes of every evaluation (best_policy is selected "
                                                            "by them)."),
                 resume: bool = typer.Option(False, help="Continue from OUT/checkpoint (same settings)."),
                 force: bool = typer.Option(False, help=FORCE_HELP),
                 threads: int = typer.Option(1, help="torch threads."),
                 progress: bool = typer.Option(True, help="Show a progress bar.")):
    """Train an expert with MaxEnt PPO on the task's own reward."""
    from ailo.stages.train_expert import train_expert as stage

    _torch_threads(threads)
    overrides = _ppo_overrides(ppo, n_envs=n_envs, n_steps=n_steps, minibatch=minibatch, epochs=epochs, lr=lr)
    _print_json(stage(task, out, mismatch=mismatch, ppo=overrides, resume=resume, force=force, show_progress=progress,
                      eval_episodes=eval_episodes, steps=steps, seed=seed, eval_every=eval_every))


@app.command("collect-expert")
@user_errors
def collect_expert(expert: Path = typer.Option(..., help="Folder written by `ailo train-expert` (or scripted:grid)."),
                   out: Path = typer.Option(..., help="Output .h5 file."),
                   transitions: Optional[int] = typer.Option(None, help="Transitions to keep [default: the task's, "
                                                                        "50; 1000 for humanoid]."),
                   rollouts: int = typer.Option(10, help="Expert episodes to run and subsample from."),
                   seed: int = typer.Option(0, help="Seed of the episodes and the subsampling."),
                   force: bool = typer.Option(False, help="Replace an --out file that is not an ailo demonstration "
                                                          "file (or an existing Minari dataset of that id)."),
                   format: str = typer.Option("hdf5", help="hdf5 (ailo's file of subsampled transitions) or minari "  # noqa: A002
                                                           "(a Minari dataset of the whole rollouts; --out is its "
                                                           "id, e.g. ailo/hopper-expert-v0).")):
    """Run the expert in its MDP and write its demonstrations (HDF5 transitions or a Minari dataset)."""
    from ailo.stages.collect_expert import collect_expert as stage

    _print_json(stage(expert, out, transitions=transitions, rollouts=rollouts, seed=seed, force=force, format=format))


@app.command()
@user_errors
def evaluate(policy: Path = typer.Option(..., help="Policy folder (OUT/policy of a training run, or the run)."),
             task: Optional[str] = typer.Option(None, help="Task [default: the policy's]."),
             mismatch: Optional[str] = typer.Option(None, help="MDP to evaluate in [default: the policy's]."),
             episodes: int = typer.Option(10, help="Evaluation episodes."),
             seed: int = typer.Option(0, help="Seed of the evaluation episodes."),
             demos: Optional[Path] = typer.Option(None, help="Demonstrations: adds the normalized return."),
             out: Optional[Path] = typer.Option(None, help="Write the JSON here too."),
             metrics: Optional[Path] = typer.Option(None, help="Write the flat metrics (return, return_std, "
                                                               "normalized, forward, only_survives, length) here, "
                                                               "for `dvc metrics`."),
             force: bool = typer.Option(False, help="Replace an --out file that is not an ailo evaluation.")):
    """Mean/std return of a policy's mean action over fresh episodes (and normalized, given demos)."""
    from ailo.stages.evaluate import evaluate as stage

    _print_json(stage(policy, task=task, mismatch=mismatch, episodes=episodes, seed=seed, demos=demos, out=out,
                      force=force, metrics=metrics))


@app.command("pretrain-red")
@user_errors
def pretrain_red(demos: str = typer.Option(..., help=DEMOS_HELP),
                 out: Path = typer.Option(..., help="Output folder for the frozen RED."),
                 epochs: Optional[int] = _red("epochs"), lr: Optional[float] = _red("lr"),
                 out_dim: Optional[int] = _red("out_dim"), folds: Optional[int] = _red("folds"),
                 ensemble: Optional[int] = _red("ensemble"), seed: Optional[int] = _red("seed"),
                 calibration: Optional[str] = _red("calibration"),
                 transitions: Optional[int] = _transitions(), expert_return: Optional[float] = _expert_return(),
                 force: bool = typer.Option(False, help=FORCE_HELP),
                 threads: int = typer.Option(1, help="torch threads.")):
    """Pretrain RED on the expert (s, s') pairs, calibrate lambda and print the noise table."""
    from ailo.stages.pretrain_red import pretrain_red as stage

    _torch_threads(threads)
    result = stage(demos, out, force=force, transitions=transitions, expert_return=expert_return, epochs=epochs, lr=lr,
                   out_dim=out_dim, folds=folds, ensemble=ensemble, seed=seed, calibration=calibration)
    _print_noise_table(result["noise_table"])
    _print_json(result)


def _print_noise_table(rows) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="mean r_RED(s, s' + noise) on the expert transitions")
    t.add_column("N/S", justify="right")
    t.add_column("mean r_RED", justify="right")
    for r in rows:
        t.add_row(f"{r['noise_to_signal']:g}", f"{r['mean_r_red']:.3f}")
    Console(stderr=True).print(t)


@app.command("red-check")
@user_errors
def red_check(red: Path = typer.Option(..., help="Folder written by `ailo pretrain-red`."),
              demos: str = typer.Option(..., help=DEMOS_HELP),
              seed: int = typer.Option(0, help="Seed of the noise (pretrain-red's --seed gives its table)."),
              transitions: Optional[int] = _transitions(), expert_return: Optional[float] = _expert_return()):
    """Print RED's noise table (the AILO paper's Table 1): mean score for N/S in {0, 0.2, 0.5, 1, 2}."""
    from ailo.stages.pretrain_red import red_check as stage

    result = stage(red, demos, seed=seed, transitions=transitions, expert_return=expert_return)
    _print_noise_table(result["noise_table"])
    _print_json(result)


@app.command()
@user_errors
def train(algo: str = typer.Option(..., help="ailo, gaifo, vail, bco, i2l or rl (or a registered plugin)."),
          task: str = typer.Option(..., help="Task."),
          mismatch: str = typer.Option(..., help="The l-MDP: none, heavy[:k], light[:k], drag[:k], or a '+' "
                                                 "composition."),
          out: Path = typer.Option(..., help="Output folder."),
          demos: Optional[str] = typer.Option(None, help=DEMOS_HELP + " All but rl need them."),
          transitions: Optional[int] = _transitions(), expert_return: Optional[float] = _expert_return(),
          red: Optional[Path] = typer.Option(None, help="Pretrained RED folder (ailo)."),
          steps: Optional[int] = _run("steps"), seed: Optional[int] = _run("seed"),
          n_envs: Optional[int] = _ppo("n_envs"), n_steps: Optional[int] = _ppo("n_steps"),
          minibatch: Optional[int] = _ppo("minibatch"), epochs: Optional[int] = _ppo("epochs"),
          lr: Optional[float] = _ppo("lr"),
          ppo: Optional[List[str]] = typer.Option(None, help=PPO_HELP),
          param: Optional[List[str]] = typer.Option(None, help=PARAM_HELP),
          eval_every: Optional[int] = _run("eval_every"), eval_episodes: Optional[int] = _run("eval_episodes"),
          final_eval_episodes: Optional[int] = _run("final_eval_episodes"),
          checkpoint_every: Optional[int] = _run("checkpoint_every"),
          resume: bool = typer.Option(False, help="Continue from OUT/checkpoint (same settings, --steps may grow)."),
          force: bool = typer.Option(False, help=FORCE_HELP),
          threads: int = typer.Option(1, help="torch threads."),
          progress: bool = typer.Option(True, help="Show a progress bar.")):
    """Train a learner in the l-MDP with one algorithm; writes policy, curve.csv, metrics.json, checkpoint."""
    from ailo.stages.train import train as stage

    _torch_threads(threads)
    overrides = _ppo_overrides(ppo, n_envs=n_envs, n_steps=n_steps, minibatch=minibatch, epochs=epochs, lr=lr)
    _print_json(stage(algo, task, mismatch, out, demos=demos, red=red, ppo=overrides,
                      params=parse_pairs(param, "param"), resume=resume, force=force, show_progress=progress,
                      transitions=transitions, expert_return=expert_return,
                      steps=steps, seed=seed, eval_every=eval_every, eval_episodes=eval_episodes,
                      final_eval_episodes=final_eval_episodes, checkpoint_every=checkpoint_every))


@app.command()
@user_errors
def render(policy: Path = typer.Option(..., help="Policy folder (OUT/policy of a training run, or the run)."),
           out: Path = typer.Option(..., help="Video to write: .gif (Pillow) or .mp4 (needs imageio-ffmpeg)."),
           task: Optional[str] = typer.Option(None, help="Task [default: the policy's]."),
           mismatch: Optional[str] = typer.Option(None, help="MDP to act in [default: the policy's]."),
           expert: Optional[Path] = typer.Option(None, help="An expert's policy folder: its episode in its own "
                                                            "e-MDP, side by side."),
           seed: int = typer.Option(0, help="Seed of the (evaluation) episode."),
           max_steps: int = typer.Option(300, help="Steps of the episode to show."),
           frame_skip: int = typer.Option(3, help="Keep every this many steps' frame."),
           size: int = typer.Option(160, help="Frame width and height in pixels."),
           fps: int = typer.Option(30, help="Frames per second of the video."),
           force: bool = typer.Option(False, help="Replace an --out file that is not a video.")):
    """Render a policy's episode offscreen (MUJOCO_GL=egl), the return drawn on the frames."""
    from ailo.stages.render import render as stage

    _print_json(stage(policy, out, task=task, mismatch=mismatch, expert=expert, seed=seed, max_steps=max_steps,
                      frame_skip=frame_skip, size=size, fps=fps, force=force))


@app.command()
@user_errors
def report(runs: List[Path] = typer.Argument(..., help="Run folders written by `ailo train`, or earlier reports "
                                                        "(their runs are merged in)."),
           out: Path = typer.Option(..., help="Output folder (report.md, table.csv, runs.csv, curves)."),
           title: str = typer.Option("ailo report", help="Title of report.md."),
           force: bool = typer.Option(False, help="Write into an --out folder that is not an earlier report "
                                                  "(only the report's own files are replaced)."),
           videos: bool = typer.Option(False, help="Embed a GIF per task and mismatch (AILO's lowest seed, or "
                                                   "the first algorithm's)."),
           expert: Optional[Path] = typer.Option(None, help="With --videos: the expert's policy folder, shown beside "
                                                            "the learner in its e-MDP.")):
    """Tables (normalized and absolute returns, forward progress, seeds) and learning curves of runs."""
    from ailo.stages.report import report as stage

    stage(runs, out, title=title, force=force, videos=videos, expert=expert)
    typer.echo((Path(out) / "report.md").read_text())


@app.command()
@user_errors
def sweep(grid: Path = typer.Argument(..., help="Grid file (YAML): runs, steps, tasks with their demos and RED, "
                                                "mismatches, algos, seeds; docs/cluster.md."),
          address: Optional[str] = typer.Option(None, help="Ray cluster to join (auto, or HOST:6379) [default: a "
                                                           "local cluster of this machine's cores]."),
          cpus_per_run: Optional[int] = typer.Option(None, help="CPUs each run takes [default: the grid's, 1]."),
          report: Optional[Path] = typer.Option(None, help="Write `ailo report` of the grid's runs here at the end.")):
    """Run a grid of trainings on Ray: finished runs are skipped, killed ones resume from their checkpoint."""
    from ailo.stages.sweep import sweep as stage

    results = stage(grid, address=address, cpus_per_run=cpus_per_run, echo=lambda m: typer.echo(m, err=True))
    failed = [r for r in results if str(r.get("status", "")).startswith("failed")]
    if report is not None:
        from ailo.stages.report import report as report_stage

        report_stage([r["out"] for r in results if (Path(r["out"]) / "metrics.json").is_file()], report, force=True)
    _print_json({"runs": len(results), "failed": len(failed),
                 "by_status": {s: sum(1 for r in results if r["status"] == s) for s in {r["status"] for r in results}}})
    if failed:
        raise typer.Exit(1)


def main() -> None:
    try:
        rc = app(standalone_mode=False)
        if isinstance(rc, int):
            sys.exit(rc)
    except typer.Exit as e:
        sys.exit(e.exit_code)
    except typer.Abort:
        typer.echo("aborted", err=True)
        sys.exit(130)
    except Exception as e:  # usage errors of typer's (vendored) click: bad option, bad value
        if hasattr(e, "format_message") and hasattr(e, "exit_code"):
            typer.echo(f"error: {e.format_message()}", err=True)
            sys.exit(2)
        raise


if __name__ == "__main__":
    main()
