"""One command per grid of results/: the task's expert, its demonstrations and RED, the imitation
runs, the report. Every step that already has its output is skipped, and a run killed mid-way
resumes from its checkpoint, so the same command continues a stopped grid.

    python bench/grid.py --list
    python bench/grid.py walker                                  # the whole grid -> results/walker
    python bench/grid.py walker --algos ailo --mismatches heavy --seeds 0     # one row of it
    python bench/grid.py ablation_walker --workers 2 --runs runs/grids

Expert, demonstrations and RED go to RUNS/experts/<task>/, the imitation runs to RUNS/<grid>/, the report
(table, curves, figures) to results/<grid>/ (``--report``); an ablation grid's report also gets the figure
of final return against the mismatch ratio (bench/ablation_plot.py). A run another grid of the same
task has already made (the ablation's heavy:2 is the Walker grid's heavy) is linked, not run again.
Everything not named here is the library's default: the one recipe of ``ailo train``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROOT = Path(__file__).resolve().parents[1]
#: The paper's grid (paper/params.yaml, also run by `dvc repro paper/dvc.yaml`): each task's expert
#: settings, and the Walker ablation's mismatches. The expert's other PPO settings are fixed below.
PAPER = yaml.safe_load((ROOT / "paper" / "params.yaml").read_text())
EXPERTS = {e["task"]: e for e in PAPER["experts"]}
EXPERT_PPO = {"minibatch": 64, "epochs": 10, "lr": 3e-4}
#: RED's settings (ailo.red.REDConfig): the library's defaults
RED: dict = {}
ALL = ["ailo", "gaifo", "vail", "i2l", "bco", "rl"]
MISMATCHES = ["heavy", "drag", "light"]
#: the ablation's ratio-1 points (heavy:1 and drag:1 are the same MDP) run once, as none
_ABLATION = list(dict.fromkeys("none" if float(m.partition(":")[2] or 0) == 1 else m
                               for m in PAPER["ablation"]["mismatches"]))

#: grid -> (task, algorithms, mismatches, seeds): the rows the project's issues ask for
GRIDS: dict[str, tuple[str, list[str], list[str], list[int]]] = {
    "hopper": ("hopper", ALL, MISMATCHES, [0, 1, 2]),
    "walker": ("walker", ["ailo", "gaifo", "i2l", "rl"], MISMATCHES, [0, 1, 2]),
    "halfcheetah": ("halfcheetah", ["ailo", "gaifo", "i2l", "rl"], MISMATCHES, [0, 1, 2]),
    "ant": ("ant", ["ailo", "gaifo"], ["drag"], [0, 1, 2]),
    "humanoid": ("humanoid", ["ailo", "gaifo"], ["drag", "light"], [0, 1, 2]),
    "ablation_walker": (PAPER["ablation"]["task"], PAPER["ablation"]["algos"], _ABLATION, PAPER["ablation"]["seeds"]),
}


def prepare(task: str, root: Path) -> tuple[Path, Path]:
    """The task's expert, demonstrations and RED under ``root`` (each made unless it exists)."""
    from ailo.stages.collect_expert import collect_expert
    from ailo.stages.pretrain_red import pretrain_red
    from ailo.stages.train_expert import train_expert

    e = EXPERTS[task]
    expert, demos, red = root / "expert", root / "demos.h5", root / "red"
    if not (expert / "metrics.json").exists():
        print(f"[{task}] expert: {e['steps']:,} env steps", flush=True)
        ppo = {**EXPERT_PPO, "n_envs": e["n_envs"], "n_steps": e["n_steps"], "target_kl": e["target_kl"]}
        train_expert(task, expert, ppo=ppo, steps=e["steps"], seed=0, eval_every=e["eval_every"], eval_episodes=5,
                     resume=(expert / "checkpoint").exists(), show_progress=True)
    if not demos.exists():
        collect_expert(expert / "best_policy", demos, transitions=e["transitions"], rollouts=10, seed=0)
    if not (red / "summary.json").exists():
        pretrain_red(demos, red, **RED)
    return demos, red


def reuse_same_runs(grid: str, runs: Path, steps: int) -> list[Path]:
    """Link the runs of ``grid`` that another grid of the same task already has (the same algorithm,
    seed, env steps, demonstrations and RED, and a mismatch that parses to the same MDP: the
    ablation's ``heavy:2`` is the Walker grid's ``heavy``) so that they are not run twice. Returns
    the links made."""
    import json

    import benchmark
    from ailo.tasks import parse_mismatch

    task, algos, mms, seeds = GRIDS[grid]
    demos, red = (runs / "experts" / task / "demos.h5").resolve(), (runs / "experts" / task / "red").resolve()
    made = []
    for other, (o_task, o_algos, o_mms, o_seeds) in GRIDS.items():
        if other == grid or o_task != task:
            continue
        pairs = [(mm, o) for mm in mms for o in o_mms if parse_mismatch(mm, task) == parse_mismatch(o, task)]
        for mm, o_mm in pairs:
            for a in [a for a in algos if a in o_algos]:
                for s in [s for s in seeds if s in o_seeds]:
                    mine, theirs = benchmark.run_folder(runs / grid, a, mm, s), benchmark.run_folder(runs / other, a, o_mm, s)
                    if mine.exists() or mine.is_symlink() or not (theirs / "metrics.json").exists():
                        continue
                    cfg = json.loads((theirs / "config.json").read_text())
                    same_data = Path(cfg["demos"]).resolve() == demos and Path(cfg.get("red") or "").resolve() == red
                    if cfg["train"]["steps"] != steps or not same_data:
                        continue
                    mine.parent.mkdir(parents=True, exist_ok=True)
                    mine.symlink_to(theirs.resolve(), target_is_directory=True)
                    made.append(mine)
    return made


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", nargs="?", choices=list(GRIDS))
    ap.add_argument("--list", action="store_true", help="print the grids and exit")
    ap.add_argument("--algos", nargs="+", default=None, help="a subset of the grid's algorithms")
    ap.add_argument("--mismatches", nargs="+", default=None, help="a subset of the grid's mismatches")
    ap.add_argument("--seeds", nargs="+", type=int, default=None, help="a subset of the grid's seeds")
    ap.add_argument("--steps", type=int, default=1_000_000, help="env steps per imitation run")
    ap.add_argument("--runs", type=Path, default=Path("runs/grids"))
    ap.add_argument("--report", type=Path, default=None, help="report folder (default: results/<grid>)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--backend", choices=["process", "ray"], default="process")
    ap.add_argument("--address", default=None)
    args = ap.parse_args(argv)
    if args.list or args.grid is None:
        for name, (task, algos, mms, seeds) in GRIDS.items():
            print(f"{name:16s} {task:12s} {' '.join(algos):30s} {' '.join(mms):50s} seeds {seeds}")
        return
    task, algos, mms, seeds = GRIDS[args.grid]
    for given, full, what in ((args.algos, algos, "algorithm"), (args.mismatches, mms, "mismatch"),
                              (args.seeds, seeds, "seed")):
        for x in given or []:
            if x not in full:
                ap.error(f"{what} {x!r} is not in grid {args.grid} ({', '.join(map(str, full))})")
    demos, red = prepare(task, args.runs / "experts" / task)
    import benchmark

    for link in reuse_same_runs(args.grid, args.runs, args.steps):
        print(f"{link.name}: the same run as {link.resolve()} (linked, not run again)")
    bench_args = ["--task", task, "--algos", *(args.algos or algos), "--mismatches", *(args.mismatches or mms),
                  "--seeds", *map(str, args.seeds or seeds), "--steps", str(args.steps), "--demos", str(demos),
                  "--red", str(red), "--runs", str(args.runs / args.grid), "--workers", str(args.workers),
                  "--backend", args.backend]
    if args.address:
        bench_args += ["--address", args.address]
    benchmark.main(bench_args)
    # the report covers every finished run of the grid, not only this command's rows
    from ailo.stages.report import report

    done = [benchmark.run_folder(args.runs / args.grid, a, m, s) for m in mms for a in algos for s in seeds]
    done = [d for d in done if (d / "metrics.json").exists()]
    out = args.report or Path("results") / args.grid
    report(done, out, title=f"{args.grid}: {task}, {len(done)} runs", force=True)
    print(f"report of {len(done)} finished runs: {out}")
    if args.grid.startswith("ablation_"):
        import ablation_plot  # final normalized return against the mismatch ratio

        ablation_plot.main([str(out / "runs.csv"), "--out", str(out)])


if __name__ == "__main__":
    main()
