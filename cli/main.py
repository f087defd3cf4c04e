"""``ailo``: the typer app. Parses and validates options, calls one stage; no algorithm code here.

Every :class:`ailo.errors.AiloError` (and a bad option) ends as one line on stderr and exit code 2.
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

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Imitation learning from observations under transition-model disparity.")

PPO_HELP = "Extra MaxEnt PPO setting KEY=VALUE (e.g. normalize-reward=false, lr-anneal=true); repeatable."
PARAM_HELP = ("Algorithm hyperparameter KEY=VALUE (see docs/algorithms), or ALGO.KEY=VALUE to apply it to "
              "ALGO only; repeatable.")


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
            fail(str(e))
        except KeyboardInterrupt:
            typer.echo("interrupted: the last checkpoint is kept; rerun with --resume to continue", err=True)
            raise typer.Exit(130)

    return wrapper


def parse_pairs(pairs: Optional[List[str]], what: str) -> dict:
    out = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            fail(f"{what} {item!r} is not KEY=VALUE: write e.g. --{what} lr=3e-4")
        out[key.strip()] = value.strip()
    return out


def _torch_threads(threads: int) -> None:
    import torch

    torch.set_num_threads(max(1, threads))


def _print_json(obj) -> None:
    typer.echo(json.dumps(obj, indent=2, default=str))


def _ppo_overrides(ppo: Optional[List[str]], **explicit) -> dict:
    d = parse_pairs(ppo, "ppo")
    d.update({k: v for k, v in explicit.items() if v is not None})
    return d


@app.command()
@user_errors
def describe(task: str = typer.Option(..., help="hopper, halfcheetah, walker, ant, humanoid or grid"),
             mismatch: str = typer.Option("none", help="none, heavy[:k], light[:k], drag[:k], a+b")):
    """Print, as JSON, the physical parameters a mismatch touches in the e-MDP and the l-MDP."""
    from ailo.tasks import describe as describe_fn

    _print_json(describe_fn(task, mismatch))


@app.command("train-expert")
@user_errors
def train_expert(task: str = typer.Option(..., help="Task to train the expert on."),
                 out: Path = typer.Option(..., help="Output folder (policy, metrics, curve, checkpoint)."),
                 steps: int = typer.Option(1_000_000, min=1, help="Env steps."),
                 seed: int = typer.Option(0),
                 mismatch: str = typer.Option("none", help="MDP the expert acts in (default: the e-MDP)."),
                 n_envs: Optional[int] = typer.Option(None, min=1), n_steps: Optional[int] = typer.Option(None, min=1),
                 minibatch: Optional[int] = typer.Option(None, min=1), epochs: Optional[int] = typer.Option(None, min=1),
                 lr: Optional[float] = typer.Option(None, min=0.0),
                 ppo: Optional[List[str]] = typer.Option(None, help=PPO_HELP),
                 eval_every: int = typer.Option(25, min=0, help="Evaluate every N iterations."),
                 eval_episodes: int = typer.Option(10, min=1),
                 resume: bool = typer.Option(False, help="Continue from OUT/checkpoint if present."),
                 threads: int = typer.Option(1, help="torch threads."),
                 progress: bool = typer.Option(True, help="Show a progress bar.")):
    """Train an expert with MaxEnt PPO on the task's reward."""
    from stages.train_expert import train_expert as stage

    _torch_threads(threads)
    overrides = _ppo_overrides(ppo, n_envs=n_envs, n_steps=n_steps, minibatch=minibatch, epochs=epochs, lr=lr)
    _print_json(stage(task, out, steps=steps, seed=seed, mismatch=mismatch, ppo=overrides, eval_every=eval_every,
                      eval_episodes=eval_episodes, resume=resume, show_progress=progress))


@app.command("collect-expert")
@user_errors
def collect_expert(expert: Path = typer.Option(..., help="Folder written by `ailo train-expert`."),
                   out: Path = typer.Option(..., help="Output .h5 file."),
                   transitions: Optional[int] = typer.Option(None, min=1,
                                                             help="Transitions to keep (default: the task's, 50)."),
                   rollouts: int = typer.Option(10, min=1, help="Expert episodes to run and subsample from."),
                   seed: int = typer.Option(0)):
    """Run the expert in its MDP, subsample (s, s') transitions, write the HDF5 demonstrations."""
    from stages.collect_expert import collect_expert as stage

    _print_json(stage(expert, out, transitions=transitions, rollouts=rollouts, seed=seed))


@app.command()
@user_errors
def evaluate(policy: Path = typer.Option(..., help="Policy folder (OUT/policy of a training run, or the run)."),
             task: Optional[str] = typer.Option(None, help="Task (default: the policy's)."),
             mismatch: Optional[str] = typer.Option(None, help="MDP to evaluate in (default: the policy's)."),
             episodes: int = typer.Option(10, min=1),
             seed: int = typer.Option(0),
             demos: Optional[Path] = typer.Option(None, help="Demonstrations: adds the normalized return."),
             out: Optional[Path] = typer.Option(None, help="Write the JSON here too.")):
    """Mean/std return of a policy's mean action over fresh episodes (and normalized, given demos)."""
    from stages.evaluate import evaluate as stage

    _print_json(stage(policy, task=task, mismatch=mismatch, episodes=episodes, seed=seed, demos=demos, out=out))


@app.command("pretrain-red")
@user_errors
def pretrain_red(demos: Path = typer.Option(..., help="Expert demonstrations (.h5)."),
                 out: Path = typer.Option(..., help="Output folder for the frozen RED."),
                 epochs: int = typer.Option(3000, min=1, help="Full-batch Adam steps."),
                 lr: float = typer.Option(1e-3, min=0.0), out_dim: int = typer.Option(64, min=1, help="K."),
                 folds: int = typer.Option(5, min=2, help="Folds of the held-out lambda calibration."),
                 ensemble: int = typer.Option(5, min=1, help="(random target, predictor) pairs averaged."),
                 seed: int = typer.Option(0), threads: int = typer.Option(1)):
    """Pretrain RED on the expert (s, s') pairs and calibrate lambda from held-out pairs."""
    from stages.pretrain_red import pretrain_red as stage

    _torch_threads(threads)
    result = stage(demos, out, epochs=epochs, lr=lr, out_dim=out_dim, folds=folds, ensemble=ensemble, seed=seed)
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
              demos: Path = typer.Option(..., help="Expert demonstrations (.h5)."),
              seed: int = typer.Option(0)):
    """Print RED's noise table (paper Table 1): mean score for N/S in {0, 0.2, 0.5, 1, 2}."""
    from stages.pretrain_red import red_check as stage

    result = stage(red, demos, seed=seed)
    _print_noise_table(result["noise_table"])
    _print_json(result)


@app.command()
@user_errors
def train(algo: str = typer.Option(..., help="ailo, gaifo, vail, bco, i2l or rl."),
          task: str = typer.Option(..., help="Task."),
          mismatch: str = typer.Option(..., help="The l-MDP: none, heavy[:k], light[:k], drag[:k], a+b."),
          out: Path = typer.Option(..., help="Output folder."),
          demos: Optional[Path] = typer.Option(None, help="Expert demonstrations (.h5); all but rl need them."),
          red: Optional[Path] = typer.Option(None, help="Pretrained RED folder (ailo)."),
          steps: int = typer.Option(1_000_000, min=1), seed: int = typer.Option(0),
          n_envs: Optional[int] = typer.Option(None, min=1), n_steps: Optional[int] = typer.Option(None, min=1),
          minibatch: Optional[int] = typer.Option(None, min=1), epochs: Optional[int] = typer.Option(None, min=1),
          lr: Optional[float] = typer.Option(None, min=0.0),
          ppo: Optional[List[str]] = typer.Option(None, help=PPO_HELP),
          param: Optional[List[str]] = typer.Option(None, help=PARAM_HELP),
          eval_every: int = typer.Option(25, min=0), eval_episodes: int = typer.Option(5, min=1),
          final_eval_episodes: int = typer.Option(10, min=1),
          checkpoint_every: int = typer.Option(10, min=0),
          resume: bool = typer.Option(False, help="Continue from OUT/checkpoint if present."),
          threads: int = typer.Option(1), progress: bool = typer.Option(True)):
    """Train a learner in the l-MDP with one algorithm; writes policy, curve.csv, metrics.json, checkpoint."""
    from stages.train import train as stage

    _torch_threads(threads)
    overrides = _ppo_overrides(ppo, n_envs=n_envs, n_steps=n_steps, minibatch=minibatch, epochs=epochs, lr=lr)
    _print_json(stage(algo, task, mismatch, out, demos=demos, red=red, steps=steps, seed=seed, ppo=overrides,
                      params=parse_pairs(param, "param"), eval_every=eval_every, eval_episodes=eval_episodes,
                      final_eval_episodes=final_eval_episodes, checkpoint_every=checkpoint_every, resume=resume,
                      show_progress=progress))


@app.command()
@user_errors
def report(runs: List[Path] = typer.Argument(..., help="Run folders written by `ailo train`."),
           out: Path = typer.Option(..., help="Output folder (report.md, table.csv, curves_*.png)."),
           title: str = typer.Option("ailo report")):
    """Table of final normalized returns and learning curves from training runs."""
    from stages.report import report as stage

    summary = stage(runs, out, title=title)
    typer.echo((Path(out) / "report.md").read_text())
    del summary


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
