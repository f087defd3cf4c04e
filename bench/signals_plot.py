"""Training signals of a committed report's runs, one panel per curve column, against env steps.

Reads the report's ``runs.csv`` and ``curves/`` (what ``ailo report`` writes), so it works on any
committed result. Each panel shows one column of ``curve.csv`` (docs/ppo.md and docs/algorithms/
say what the columns mean), one line per run; ``--log`` puts a column on a log scale (alpha spans decades).

    python bench/signals_plot.py results/humanoid --columns eval_normalized train_length alpha \\
        --log alpha --out results/humanoid/signals_drag.png --mismatch drag:2

``--table`` also prints, as Markdown, each column's last value per run, as mean ± sample std (ddof 1) over
the seeds of each report row and mismatch, with the seed count: the numbers behind the panels' right ends.
A row whose curves log none of the columns is left out.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("report", type=Path, help="a folder written by `ailo report` (runs.csv, curves/)")
    ap.add_argument("--columns", nargs="+", required=True, help="curve.csv columns, one panel each")
    ap.add_argument("--log", nargs="*", default=[], help="columns to draw on a log scale")
    ap.add_argument("--mismatch", help="only the runs of this mismatch (as runs.csv spells it, e.g. drag:2)")
    ap.add_argument("--out", type=Path, required=True, help="the figure (.png)")
    ap.add_argument("--table", action="store_true",
                    help="also print each column's last value per run as a Markdown table (mean ± std over seeds)")
    args = ap.parse_args(argv)
    from ailo.errors import AiloError
    from ailo.stages.report import curve_series, read_report_csv, report_curves

    runs_csv = args.report / "runs.csv"
    if not runs_csv.is_file():
        ap.error(f"{runs_csv} does not exist: pass a folder written by `ailo report`")
    try:
        curves = [(r, c) for r, c in report_curves(args.report) if args.mismatch in (None, r["mismatch"])]
        rows = [read_report_csv(path) for _, path in curves]
    except AiloError as e:
        ap.error(str(e))
    if not curves:
        ap.error(f"no run of mismatch {args.mismatch!r} in {runs_csv}: use one of its mismatch column's values")
    if unknown := sorted(set(args.log) - set(args.columns)):
        ap.error(f"--log {' '.join(unknown)}: not among --columns")
    # a column one method logs (AILO's advisor_*) may be missing from another's curve
    header = {k for curve in rows for row in curve[:1] for k in row}
    if missing := [c for c in args.columns if c not in header]:
        ap.error(f"column(s) {', '.join(missing)} in none of the curves: use curve.csv's header ({curves[0][1]})")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(args.columns), 1, figsize=(8, 2.2 * len(args.columns)), sharex=True,
                             squeeze=False)
    for ax, col in zip(axes[:, 0], args.columns):
        for (r, _), curve in zip(curves, rows):
            xs, ys = curve_series(curve, col)
            if col in args.log:
                xs, ys = xs[ys > 0], ys[ys > 0]
            ax.plot(xs, ys, lw=1, label=f"{r['row']} {r['mismatch']} s{r['seed']}")
        ax.set_ylabel(col, fontsize=8)
        if col in args.log:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("env steps")
    fig.suptitle(f"{args.report.name}: training signals", fontsize=10)
    # the legend below the panels, in as many columns as its longest label allows
    handles, labels = axes[0, 0].get_legend_handles_labels()
    ncol = max(1, min(3, 100 // max(len(t) for t in labels)))
    legend_in = 0.18 * -(-len(labels) // ncol) + 0.2
    fig.set_size_inches(8, 2.2 * len(args.columns) + legend_in)
    fig.legend(handles, labels, loc="lower center", fontsize=7, ncol=ncol, frameon=False)
    fig.tight_layout(rect=(0, legend_in / fig.get_size_inches()[1], 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(args.out)
    print(f"wrote {args.out} ({len(curves)} runs x {len(args.columns)} columns)")
    if args.table:
        print(last_value_table(curves, rows, args.columns))


def last_value_table(curves: list[tuple[dict, Path]], rows: list[list[dict]], columns: list[str]) -> str:
    """Markdown: per (report row, mismatch), each column's last set value per run, mean ± std over the runs."""
    from ailo.stages.report import curve_series, stats

    groups: dict[tuple[str, str], list[list[dict]]] = {}
    for (r, _), curve in zip(curves, rows):
        groups.setdefault((r["row"], r["mismatch"]), []).append(curve)
    lines = ["| row | mismatch | " + " | ".join(f"{c} (last)" for c in columns) + " |",
             "|---|---|" + "---|" * len(columns)]
    for (row, mismatch), runs in groups.items():
        cells = []
        for col in columns:
            last = [float(ys[-1]) if len(ys) else None for ys in (curve_series(c, col)[1] for c in runs)]
            mean, std, n = stats(last)
            cells.append("-" if mean is None else f"{mean:.3g} ± {'-' if std is None else f'{std:.2g}'} (n={n})")
        if any(c != "-" for c in cells):          # a row that logs none of the columns is left out
            lines.append(f"| {row} | {mismatch} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
