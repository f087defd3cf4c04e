"""Is a rerun bit-identical to a committed run? Compare two training curves (``curve.csv``) row by row.

Every evaluation row the two curves share (same ``iteration``, a non-empty ``eval_return`` in both) is
compared in every column but the clock's (``rollout_time``, ``wall_time``), as the strings the trainer
wrote: one line per row, the differing columns named. Use it to decide whether a committed run made by an
older commit still stands for today's code: rerun its command for a while, stop it, and compare.

    python bench/curve_diff.py runs/rerun/rl-heavy-s100/curve.csv \\
        results/hopper_ent6_i2l_rl/curves/hopper_heavy-2_rl__ppo.entropy-target_-6.0_s100.csv

Exit status 0 when at least one row is shared and every shared row is identical, 1 when any differs, 2 on
bad input (a file that is missing or not a curve, or no evaluation row in common).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

#: Columns the clock writes: they differ between two runs of the same computation.
CLOCK = ("rollout_time", "wall_time")


def _eval_rows(path: Path) -> tuple[list[str], dict[str, dict]]:
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            cols = list(reader.fieldnames or [])
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise SystemExit(f"error: cannot read {path} ({type(e).__name__}): pass a run's curve.csv") from None
    if "iteration" not in cols or "eval_return" not in cols:
        raise SystemExit(f"error: {path} has no iteration and eval_return columns: pass a run's curve.csv")
    return cols, {r["iteration"]: r for r in rows if r.get("eval_return")}


def compare(a: Path, b: Path) -> list[tuple[str, int, list[str]]]:
    """``(iteration, columns compared, differing columns)`` for each evaluation row of ``a`` and ``b``
    with the same iteration, in ``a``'s order; columns either curve lacks count as differing."""
    cols_a, rows_a = _eval_rows(a)
    cols_b, rows_b = _eval_rows(b)
    cols = [c for c in dict.fromkeys(cols_a + cols_b) if c not in CLOCK]
    out = []
    for it, ra in rows_a.items():
        rb = rows_b.get(it)
        if rb is not None:
            out.append((it, len(cols), [c for c in cols if ra.get(c) != rb.get(c)]))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rerun", type=Path, help="curve.csv of the rerun (may stop early)")
    p.add_argument("committed", type=Path, help="the curve to compare it with")
    args = p.parse_args(argv)
    try:
        rows = compare(args.rerun, args.committed)
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    if not rows:
        print(f"error: {args.rerun} and {args.committed} share no evaluation row: rerun the same command "
              f"until its first evaluation", file=sys.stderr)
        return 2
    for it, n, diff in rows:
        print(f"iteration {it}: " + (f"identical in all {n} columns" if not diff
                                     else f"{len(diff)} of {n} columns differ: {', '.join(diff)}"))
    same = sum(not d for _, _, d in rows)
    print(f"{same} of {len(rows)} shared evaluation rows identical (clock columns left out: {', '.join(CLOCK)})")
    return 0 if same == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
