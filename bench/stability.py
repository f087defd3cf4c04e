"""How stable each method is late in training: from the committed evaluation curves of ``ailo report``.

For every (grid, task, mismatch, report row) of a committed report (its ``runs.csv`` and ``curves/``):
the best evaluation a run reached (peak), its final one, the drop between them, and the share of its
evaluations after ``--after`` env steps that lie more than ``--margin`` (normalized return) below the
best it had reached so far: 0 for a run that holds what it learned, near 1 for one that learned and
then collapsed; and, over those late iterations, the mean evaluation (the mean action) beside the mean
of the training episodes (the stochastic policy PPO learns from). Means over runs; the runs are the grid's seeds.

    python bench/stability.py results --grids hopper walker > results/stability.md
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def run_stats(path: Path, after: int, margin: float) -> dict | None:
    from ailo.stages.report import read_report_csv

    rows = [r for r in read_report_csv(path) if r.get("eval_normalized")]
    if not rows:
        return None
    ev = [float(r["eval_normalized"]) for r in rows]
    steps = [int(float(r["env_steps"])) for r in rows]
    late, best = [], float("-inf")
    for e, s in zip(ev, steps):
        best = max(best, e)
        if s > after:
            late.append(best - e > margin)
    # the same late iterations seen twice: the evaluation (the policy's mean action) and the training
    # episodes that ended in that iteration (the stochastic policy PPO learns from)
    late_rows = [r for r, s in zip(rows, steps) if s > after]
    train = [float(r["train_normalized"]) for r in late_rows if r.get("train_normalized")]
    train = [t for t in train if not math.isnan(t)]      # an iteration in which no episode ended
    return {"peak": max(ev), "final": ev[-1], "drop": max(ev) - ev[-1],
            "late_below": sum(late) / len(late) if late else float("nan"),
            "late_eval": statistics.fmean(float(r["eval_normalized"]) for r in late_rows) if late_rows else float("nan"),
            "late_train": statistics.fmean(train) if train else float("nan")}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", type=Path)
    ap.add_argument("--grids", nargs="+", required=True, help="report folders under RESULTS")
    ap.add_argument("--after", type=int, default=500_000, help="late = evaluations after this many env steps")
    ap.add_argument("--margin", type=float, default=0.2, help="normalized return below the best so far")
    args = ap.parse_args(argv)
    from ailo.errors import AiloError
    from ailo.stages.report import report_curves

    groups = defaultdict(list)
    try:
        for grid in args.grids:
            for r, curve in report_curves(args.results / grid):
                got = run_stats(curve, args.after, args.margin)
                if got:
                    groups[(grid, r["task"], r["mismatch"], r["row"])].append(got)
    except AiloError as e:
        ap.error(str(e))
    print(f"Command: `python bench/stability.py {args.results} --grids {' '.join(args.grids)}` "
          f"(late = after {args.after:,} env steps; margin {args.margin}). Normalized returns; means over runs.\n")
    print("| grid | task | mismatch | algorithm | runs | peak | final | peak - final | late evaluations "
          f"> {args.margin} below the best so far | late: evaluation | late: training episodes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (grid, task, mm, algo), runs in sorted(groups.items()):
        m = {k: statistics.fmean(r[k] for r in runs) for k in runs[0]}
        print(f"| {grid} | {task} | {mm} | {algo} | {len(runs)} | {m['peak']:.2f} | {m['final']:.2f} | "
              f"{m['drop']:.2f} | {m['late_below']:.0%} | {m['late_eval']:.2f} | {m['late_train']:.2f} |")


if __name__ == "__main__":
    main()
