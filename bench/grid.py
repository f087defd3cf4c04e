"""One command per grid of results/: the task's expert, its demonstrations and RED, the imitation
runs, the report. Every step that already has its output is skipped, and a run killed mid-way
resumes from its checkpoint, so the same command continues a stopped grid.

    python bench/grid.py --list
    python bench/grid.py walker                                  # the whole grid -> results/walker
    python bench/grid.py walker --algos ailo --mismatches heavy --seeds 0     # one row of it
    python bench/grid.py ablation_walker --workers 2 --runs runs/grids

Expert, demonstrations and RED go to RUNS/experts/<task>/, the imitation runs to RUNS/<grid>/, the report
(table, curves, figures) to results/<grid>/ (``--report``). Everything not named here is the
library's default: the one recipe of ``ailo train``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: The expert recipe of results/expert_<task>/ (one env x 2048 steps, like the paper's PPO table);
#: only the budget differs between tasks.
EXPERT_PPO = {"n_envs": 1, "n_steps": 2048, "minibatch": 64, "epochs": 10, "lr": 3e-4}
EXPERT_STEPS = {"hopper": 1_000_000, "walker": 1_500_000, "halfcheetah": 3_000_000, "ant": 2_000_000,
                "humanoid": 2_000_000}
#: RED's settings (ailo.red.REDConfig): the library's defaults
RED: dict = {}
ALL = ["ailo", "gaifo", "vail", "i2l", "bco", "rl"]
MISMATCHES = ["heavy", "drag", "light"]

#: grid -> (task, algorithms, mismatches, seeds): the rows the project's issues ask for
GRIDS: dict[str, tuple[str, list[str], list[str], list[int]]] = {
    "hopper": ("hopper", ALL, MISMATCHES, [0, 1, 2]),
    "walker": ("walker", ["ailo", "gaifo", "i2l", "rl"], MISMATCHES, [0, 1, 2]),
    "halfcheetah": ("halfcheetah", ["ailo", "gaifo", "i2l", "rl"], MISMATCHES, [0, 1, 2]),
    "ant": ("ant", ["ailo", "gaifo"], ["drag"], [0, 1, 2]),
    "humanoid": ("humanoid", ["ailo", "gaifo"], ["drag", "light"], [0, 1, 2]),
    "ablation_walker": ("walker", ["ailo", "gaifo"],
                        ["none", "heavy:1.5", "heavy:2", "heavy:3", "drag:1.5", "drag:2", "drag:3"], [0, 1]),
}


def prepare(task: str, root: Path) -> tuple[Path, Path]:
    """The task's expert, demonstrations and RED under ``root`` (each made unless it exists)."""
    from ailo.stages.collect_expert import collect_expert
    from ailo.stages.pretrain_red import pretrain_red
    from ailo.stages.train_expert import train_expert

    expert, demos, red = root / "expert", root / "demos.h5", root / "red"
    if not (expert / "metrics.json").exists():
        print(f"[{task}] expert: {EXPERT_STEPS[task]:,} env steps", flush=True)
        train_expert(task, expert, ppo=dict(EXPERT_PPO), steps=EXPERT_STEPS[task], seed=0, eval_every=20,
                     eval_episodes=5, resume=(expert / "checkpoint").exists(), show_progress=True)
    if not demos.exists():
        collect_expert(expert / "best_policy", demos, rollouts=10, seed=0)
    if not (red / "summary.json").exists():
        pretrain_red(demos, red, **RED)
    return demos, red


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

    bench_args = ["--task", task, "--algos", *(args.algos or algos), "--mismatches", *(args.mismatches or mms),
                  "--seeds", *map(str, args.seeds or seeds), "--steps", str(args.steps), "--demos", str(demos),
                  "--red", str(red), "--runs", str(args.runs / args.grid), "--workers", str(args.workers),
                  "--backend", args.backend]
    if args.address:
        bench_args += ["--address", args.address]
    benchmark.main(bench_args)
    # the report covers every finished run of the grid, not only this command's rows
    from ailo.stages.report import report

    done = [args.runs / args.grid / f"{a}-{m}-s{s}" for m in mms for a in algos for s in seeds]
    done = [d for d in done if (d / "metrics.json").exists()]
    out = args.report or Path("results") / args.grid
    report(done, out, title=f"{args.grid}: {task}, {len(done)} runs", force=True)
    print(f"report of {len(done)} finished runs: {out}")


if __name__ == "__main__":
    main()
