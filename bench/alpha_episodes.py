"""Did the episodes collapse once alpha rose? One line per run of a committed report.

For each run in a report folder (``runs.csv`` and ``curves/``, what ``ailo report`` writes) it
finds the first evaluation row where the entropy coefficient ``alpha`` passed ``--alpha`` and
prints the longest training episodes before it, the shortest after it, alpha's peak and the final
evaluation. A run *collapses* when its shortest episodes after that point fall below
``--min-length`` steps. The curves hold one row per evaluation (every ``eval_every`` iterations),
so these are the values at that resolution, recomputable from the committed files.

    python bench/alpha_episodes.py results/humanoid results/humanoid_screen
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def summarize(rows: list[dict], alpha: float, min_length: float) -> dict | None:
    """The episode lengths around alpha's first pass over ``alpha`` (None if it never passed)."""
    from ailo.stages.report import curve_series

    steps_a, alphas = curve_series(rows, "alpha")
    steps_l, lengths = curve_series(rows, "train_length")
    _, evals = curve_series(rows, "eval_normalized")
    passed = steps_a[alphas > alpha]
    if not len(passed) or not len(lengths):
        return None
    at = float(passed[0])
    before, after = lengths[steps_l < at], lengths[steps_l >= at]
    shortest = float(after.min()) if len(after) else None
    return {"alpha_passed_at": int(at), "longest_before": float(before.max()) if len(before) else None,
            "shortest_after": shortest, "alpha_peak": float(alphas.max()),
            "final_normalized": float(evals[-1]) if len(evals) else None,
            "collapsed": shortest is not None and shortest < min_length}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reports", nargs="+", type=Path, help="folders written by `ailo report` (runs.csv, curves/)")
    ap.add_argument("--alpha", type=float, default=1e-3, help="the alpha level that marks the rise (default 1e-3)")
    ap.add_argument("--min-length", type=float, default=100.0,
                    help="episodes shorter than this after the rise count as a collapse (default 100)")
    args = ap.parse_args(argv)
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv, report_curves

    def fmt(x, spec):
        return "-" if x is None else format(x, spec)

    lines = ["| report | run | seed | alpha passed at | longest before | shortest after | alpha peak | "
             "final normalized | collapsed |", "|---|---|---|---|---|---|---|---|---|"]
    for folder in args.reports:
        if not (folder / "runs.csv").is_file():
            ap.error(f"{folder}/runs.csv does not exist: pass a folder written by `ailo report`")
        try:
            curves = report_curves(folder)
            for r, path in curves:
                s = summarize(read_report_csv(path), args.alpha, args.min_length)
                run = f"{r['row']} {r['mismatch']}"
                if s is None:
                    lines.append(f"| {folder.name} | {run} | {r['seed']} | never | - | - | - | - | no |")
                    continue
                lines.append(f"| {folder.name} | {run} | {r['seed']} | {s['alpha_passed_at']:,} | "
                             f"{fmt(s['longest_before'], '.0f')} | {fmt(s['shortest_after'], '.0f')} | "
                             f"{s['alpha_peak']:.3g} | {fmt(s['final_normalized'], '.3f')} | "
                             f"{'yes' if s['collapsed'] else 'no'} |")
        except AiloError as e:
            ap.error(str(e))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
