"""The runs of some algorithms from a committed report, as a report folder `ailo report` can merge.

`ailo report` merges earlier reports whole. To rebuild a table with one algorithm's runs replaced
(e.g. AILO rerun under a new default beside the committed baselines), take the other algorithms'
rows and curves with this script, then pass its folder with the new runs:

    python bench/report_subset.py results/hopper --algos gaifo vail i2l bco rl --out /tmp/hopper_baselines
    ailo report /tmp/hopper_baselines runs/new/ailo-* --out results/hopper_new
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("report", type=Path, help="a folder written by `ailo report` (runs.csv, curves/)")
    ap.add_argument("--algos", nargs="+", required=True, help="the algorithms whose runs to keep")
    ap.add_argument("--out", type=Path, required=True, help="a new folder (runs.csv and curves/)")
    args = ap.parse_args(argv)
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv, report_curves

    if args.out.exists():
        ap.error(f"{args.out} exists: pass a new folder")
    try:
        rows = read_report_csv(args.report / "runs.csv")
        curves = report_curves(args.report)
    except AiloError as e:
        ap.error(str(e))
    present = {r.get("algo") for r in rows}
    if unknown := sorted(set(args.algos) - present):
        ap.error(f"--algos {' '.join(unknown)}: not in {args.report}/runs.csv (it has {', '.join(sorted(present))})")
    keep = [(r, c) for r, c in curves if r.get("algo") in args.algos]
    if missing := [c for _, c in keep if not c.is_file()]:
        ap.error(f"{missing[0]} is missing: pass the whole report folder `ailo report` wrote")
    tmp = args.out.with_name(args.out.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "curves").mkdir(parents=True)
    with (tmp / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows(r for r, _ in keep)
    for _, c in keep:
        shutil.copyfile(c, tmp / "curves" / c.name)
    tmp.rename(args.out)
    print(f"{len(keep)} of {len(rows)} runs ({', '.join(args.algos)}) -> {args.out}")


if __name__ == "__main__":
    main()
