"""The compute table of results/: env steps and wall time of every committed run, from the runs'
own curves (the ``wall_time`` and ``env_steps`` of each curve's last row), and what the AILO paper's
full grid would take at those speeds.

    python bench/compute_table.py results > results/compute.md

Imitation runs are read from every report under ``results/`` (its ``runs.csv`` names each run's task
and algorithm, ``curves/`` holds its evaluations), sub-reports included; a grid is a top-level folder.
A curve that a report copies from another (a pooled report, or earlier runs beside new ones) counts
once, under the first grid in name order that holds it. ``superseded/`` is left out.
Experts are read from ``results/expert_<task>/curve.csv``.
The times are those measured here: one run per core, usually beside a second run on the other core.
"""

from __future__ import annotations

import hashlib
import statistics
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TASKS = ["hopper", "halfcheetah", "walker", "ant", "humanoid"]
ALGOS = ["ailo", "gaifo", "vail", "i2l", "bco", "rl"]
#: the paper's grid: 5 tasks x 3 mismatches x 6 algorithms x 6 seeds, and its Walker ablation
#: (8 points x 2 algorithms x 2 seeds)
PAPER_RUNS_PER_TASK = 3 * 6 * 6
ABLATION_RUNS = 32
#: folders of results/ that are not grids of this code: runs of code that was replaced
SKIP = {"superseded"}


def _last(path: Path) -> tuple[int, float] | None:
    from ailo.stages.report import read_report_csv

    rows = read_report_csv(path)
    if not rows or not rows[-1].get("wall_time"):
        return None
    return int(float(rows[-1]["env_steps"])), float(rows[-1]["wall_time"])


def main(root: Path) -> None:
    from ailo.stages.report import report_curves

    runs = defaultdict(list)      # (grid, task, algo) -> [(steps, seconds)]
    seen = set()                  # reports copy curves of other reports (pooled, or beside new runs): count each once
    for grid in sorted(p for p in root.iterdir() if p.is_dir() and p.name not in SKIP):
        for table in sorted(grid.rglob("runs.csv")):
            for run, curve in report_curves(table.parent):
                digest = hashlib.sha256(curve.read_bytes()).hexdigest()
                if run["task"] not in TASKS or digest in seen:
                    continue
                seen.add(digest)
                got = _last(curve)
                if got:
                    runs[(grid.name, run["task"], run["algo"])].append(got)
    experts = {}
    for task in TASKS:
        f = root / f"expert_{task}" / "curve.csv"
        got = _last(f) if f.exists() else None
        if got:
            experts[task] = got

    out = ["Command: `python bench/compute_table.py results > results/compute.md`. Wall times are the runs' own "
           "(`wall_time` of each curve's last row), one run per core on this project's 2-core machine, usually "
           "beside a second run, not always the same machine (from 2026-12-24 ~15:30 UTC runs were made on another "
           "CPU kind, 1.5-3x faster a run, and those folders' COMMAND.md say so); some ran beside a "
           "pipeline or a test suite too, or were paused for a "
           "throughput measurement (the medians below are robust to those few). A run held by several folders "
           "(a table that reuses another's runs) is counted once, under the first of them in name order.", "",
           "| grid | task | algorithm | runs | env steps | wall time, total | minutes per 1M steps (median) |",
           "|---|---|---|---|---|---|---|"]
    per_m = defaultdict(list)     # (task, algo) -> minutes per 1M steps, every run
    grids = defaultdict(lambda: [0, 0, 0.0])
    for (grid, task, algo), items in sorted(runs.items()):
        steps = sum(s for s, _ in items)
        secs = sum(t for _, t in items)
        mins = [t / 60 / (s / 1e6) for s, t in items]
        per_m[(task, algo)] += mins
        g = grids[grid]
        g[0] += len(items)
        g[1] += steps
        g[2] += secs
        out.append(f"| {grid} | {task} | {algo} | {len(items)} | {steps:,} | {secs / 3600:.2f} h | "
                   f"{statistics.median(mins):.1f} |")
    out += ["", "| grid | runs | env steps | wall time (sum over runs) |", "|---|---|---|---|"]
    for grid, (n, steps, secs) in sorted(grids.items()):
        out.append(f"| {grid} | {n} | {steps:,} | {secs / 3600:.2f} h |")
    out += ["", "| expert | env steps | wall time |", "|---|---|---|"]
    for task, (steps, secs) in experts.items():
        out.append(f"| {task} | {steps:,} | {secs / 60:.1f} min |")

    # the paper's grid at the measured speeds: per task, the median minutes per 1M-step run over
    # every run measured on it (robust to runs that were paused); a task without runs is left out
    total_min, missing = 0.0, []
    lines = []
    for task in TASKS:
        m = [x for (t, _), xs in per_m.items() if t == task for x in xs]
        if not m:
            missing.append(task)
            continue
        n = PAPER_RUNS_PER_TASK + (ABLATION_RUNS if task == "walker" else 0)
        med = statistics.median(m)
        total_min += n * med
        lines.append(f"| {task} | {n} | {med:.1f} | {n * med / 60:.1f} |")
    out += ["", "The paper's grid (1M env steps per run) at these speeds, one run per core:", "",
            "| task | runs | minutes per run | core-hours |", "|---|---|---|---|", *lines,
            f"| all measured | | | **{total_min / 60:.1f}** |"]
    if missing:
        out.append(f"\nNot measured (no imitation runs committed): {', '.join(missing)}.")
    print("\n".join(out))


if __name__ == "__main__":
    from ailo.errors import AiloError

    if len(sys.argv) != 2 or not Path(sys.argv[1]).is_dir():
        print("usage: python bench/compute_table.py RESULTS_DIR", file=sys.stderr)
        sys.exit(2)
    try:
        main(Path(sys.argv[1]))
    except AiloError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
