"""One method against the best of the others, per mismatch, from committed runs.csv files.

Reads the comparison that the Hopper tables are judged by: for each mismatch, the method's final
normalized return (mean ± sample std, ddof 1, over seeds) beside each other row's, the best other row
(the higher final mean), the difference of the means, and the reading:

- **lead**: the method's mean is above the best other's by more than the larger of the two stds;
- **loss**: below it by more than the larger std;
- **tie (above)** / **tie (below)**: otherwise, on the side the means fall.

"At or above" counts the mismatches where the method's mean is not below the best other's. Beside it the
paired reading: the per-seed difference (method − best other, same seed and data), its mean ± std, and on
how many seeds the method ended higher. Only seeds where every compared row finished are read; the seeds
a row lacks are listed. Each ``--seeds`` gives one block over those seeds (all seeds when left out), so
seeds 0-2 and 3-5 can be read apart and together.

    python bench/ranking.py results/hopper_six_seeds/comparison/runs.csv --method ailo --against vail \\
        --against gaifo --seeds 0,1,2 --seeds 3,4,5 --seeds 0,1,2,3,4,5

    python bench/ranking.py results/hopper_six_seeds/ablation/runs.csv --method ailo \\
        --against 'ailo (advisor-reward="constant")' --against 'ailo (advisor-lr=0.0)' --mismatch heavy:2

Rows are the report's row labels (``ailo``, ``ailo (advisor-lr=0.0)``); every other label in the files is
compared when ``--against`` is left out. Bad input (not a report's runs.csv, a label or mismatch that
matches no run, one run twice, no seed that every row finished) is refused in one line with exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from screen_table import _rows  # noqa: E402  (bench/ is not a package)


def runs(paths: list[Path]) -> dict[tuple[str, str, str], dict]:
    """``{(row label, mismatch, seed): run}`` over every file; a run found twice is refused."""
    out: dict[tuple[str, str, str], dict] = {}
    for path in paths:
        for r in _rows(path):
            key = (r["row"], r["mismatch"], r["seed"])
            if key in out:
                raise SystemExit(f"error: run {key[0]!r} under {key[1]} seed {key[2]} is in {out[key]['_file']} and "
                                 f"{path}: pass each run once")
            out[key] = {**r, "_file": str(path)}
    return out


def larger_std(*stds: float | None) -> float | None:
    """The larger of the sample stds that exist (``None``: one run, no std), or ``None`` if none does."""
    have = [s for s in stds if s is not None]
    return max(have) if have else None


def verdict(diff: float, larger_std: float | None) -> str:
    """The reading of ``diff`` = method mean − best other mean against the larger of their stds."""
    spread = 0.0 if larger_std is None else larger_std
    if diff > spread:
        return "lead"
    if diff < -spread:
        return "loss"
    return "tie (above)" if diff >= 0 else "tie (below)"


def _cell(vals: list[float], last5: list[float]) -> str:
    from ailo.stages.report import stats

    mean, std, _ = stats(vals)
    return f"{mean:.3f} ± {'-' if std is None else f'{std:.3f}'} ({stats(last5)[0]:.3f})"


def block(table: dict, method: str, others: list[str], mismatches: list[str], seeds: set[str] | None) -> str:
    """The markdown block for one seed set: one row per mismatch, then the count."""
    from ailo.stages.report import stats

    head = ("| mismatch | seeds | " + " | ".join([method, *others]) + " | best other | difference | larger std | "
            "reading | per seed (method − best) | paired mean ± std | method higher |")
    lines = [head, "|" + "---|" * (len(others) + 10)]
    counts = {"at or above": 0, "lead": 0, "loss": 0}
    notes = []
    for mm in mismatches:
        have = {row: {s for (r, m, s) in table if r == row and m == mm} for row in [method, *others]}
        for row, got in have.items():
            if not got:
                raise SystemExit(f"error: no run {row!r} under {mm}: check the row labels and mismatches "
                                 f"against the runs.csv")
        common = set.intersection(*have.values())
        if seeds is not None:
            common &= seeds
        if not common:
            raise SystemExit(f"error: under {mm} no seed of {sorted(seeds) if seeds else 'the files'} was finished "
                             f"by every row: name seeds each row has")
        lacking = {row: sorted((seeds or set().union(*have.values())) - got, key=int) for row, got in have.items()}
        for row, miss in lacking.items():
            if miss:
                notes.append(f"- {mm}: {row} lacks seed{'s' if len(miss) > 1 else ''} {', '.join(miss)}")
        order = sorted(common, key=int)

        def col(row: str, name: str) -> list[float]:
            return [float(table[(row, mm, s)][name]) for s in order]

        means = {row: stats(col(row, "final_normalized"))[0] for row in others}
        best = max(others, key=lambda row: means[row])
        m_mean, m_std, _ = stats(col(method, "final_normalized"))
        b_std = stats(col(best, "final_normalized"))[1]
        diff = m_mean - means[best]
        larger = larger_std(m_std, b_std)
        reading = verdict(diff, larger)
        paired = [a - b for a, b in zip(col(method, "final_normalized"), col(best, "final_normalized"))]
        p_mean, p_std, _ = stats(paired)
        counts["at or above"] += diff >= 0
        counts["lead"] += reading == "lead"
        counts["loss"] += reading == "loss"
        cells = [_cell(col(row, "final_normalized"), col(row, "last5_normalized")) for row in [method, *others]]
        lines.append(f"| {mm} | {', '.join(order)} | " + " | ".join(cells) + f" | {best} | {diff:+.3f} | "
                     f"{'-' if larger is None else f'{larger:.3f}'} | {reading} | "
                     + " / ".join(f"{d:+.3f}" for d in paired)
                     + f" | {p_mean:+.3f} ± {'-' if p_std is None else f'{p_std:.3f}'} | "
                     f"{sum(d > 0 for d in paired)} of {len(paired)} |")
    n = len(mismatches)
    lines.append("")
    lines.append(f"{method} at or above the best other on {counts['at or above']} of {n}; leads on {counts['lead']}, "
                 f"loses on {counts['loss']} (cells: final mean ± std (last-5 mean))")
    return "\n".join(lines + ([""] + notes if notes else []))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs_csv", nargs="+", type=Path, help="runs.csv files of `ailo report`")
    p.add_argument("--method", required=True, help="the row label read against the others, e.g. ailo")
    p.add_argument("--against", action="append", help="a row label to compare with (repeat); all others if left out")
    p.add_argument("--mismatch", action="append", help="a mismatch to read (repeat); all in the files if left out")
    p.add_argument("--seeds", action="append", help="comma-separated seeds for one block (repeat); all if left out")
    args = p.parse_args(argv)
    try:
        table = runs(args.runs_csv)
        labels = list(dict.fromkeys(r for (r, _, _) in table))
        if args.method not in labels:
            raise SystemExit(f"error: no row {args.method!r} in the files (rows: {', '.join(labels)}): pass --method "
                             f"as the report labels it")
        others = args.against or [row for row in labels if row != args.method]
        if not others or args.method in others:
            raise SystemExit("error: compare the method with at least one other row: pass --against LABEL")
        mismatches = args.mismatch or list(dict.fromkeys(m for (_, m, _) in table))
        seed_sets = [None] if not args.seeds else [{s.strip() for s in spec.split(",") if s.strip()}
                                                   for spec in args.seeds]
        for spec, seeds in zip(args.seeds or [], seed_sets):
            if not seeds or not all(s.isdigit() for s in seeds):
                raise SystemExit(f"error: --seeds {spec!r} is not a comma-separated list of seeds: e.g. --seeds 0,1,2")
        out = []
        for seeds in seed_sets:
            title = "all seeds" if seeds is None else "seeds " + ", ".join(sorted(seeds, key=int))
            out.append(f"### {title}\n\n" + block(table, args.method, others, mismatches, seeds))
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    print("\n\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
