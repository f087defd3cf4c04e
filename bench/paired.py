"""Paired comparison of one setting in a committed report: each run beside its twin of the same seed.

A report that holds runs of one algorithm and mismatch that differ in one setting (its rows are
labelled ``ailo (ppo.entropy-bonus="loss")`` and ``ailo (ppo.entropy-bonus="reward")``) gets one
table row per algorithm x mismatch x other settings: each seed's final / last-5 normalized return
for the base value and for every other value, the mean ± sample std (ddof 1) of the per-seed
differences, and on how many seeds the other value ended higher. Then the same summed up per
algorithm and over all pairs. A difference counts the seeds run with both values; a seed without
the base value, or with it alone, is listed as unpaired.

    python bench/paired.py results/hopper_entropy_screen --setting ppo.entropy-bonus --base reward

``--ignore NAME`` leaves a setting out of the pairing key, for arms that a setting cannot change (the
constant advisor reward is the same run at every advisor temperature): runs then pair across its
values, and the output says which settings were ignored.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

METRICS = ("final_normalized", "last5_normalized")


def _value(v: str) -> str:
    """A label's value as typed on the command line: ``"loss"`` -> ``loss``; ``true``, ``1.0`` kept."""
    try:
        return json.loads(v) if v.startswith('"') else v
    except json.JSONDecodeError:
        return v


def _diff_cell(diffs: list[float]) -> str:
    from ailo.stages.report import stats

    mean, std, n = stats(diffs)
    if mean is None:
        return "-"
    return f"{mean:+.2f}" + (f" ± {std:.2f}" if std is not None else "") + f" (n={n})"


def pairs(rows: list[dict], setting: str, ignore: tuple[str, ...] = ()) -> tuple[dict, list[str]]:
    """``{(algo, mismatch, other settings): {seed: {value: row}}}`` and the runs.csv rows left out
    (no such setting in their label); settings named in ``ignore`` are left out of the key."""
    from ailo.stages.report import label_settings, row_label

    groups: dict[tuple, dict] = defaultdict(lambda: defaultdict(dict))
    skipped = []
    for r in rows:
        settings = {k: _value(v) for k, v in label_settings(row_label(r)).items()}
        if setting not in settings:
            skipped.append(r["row"])
            continue
        value = settings.pop(setting)
        for name in ignore:
            settings.pop(name, None)
        others = ", ".join(f"{k}={v}" for k, v in sorted(settings.items()))
        groups[(r["algo"], r["mismatch"], others)][int(r["seed"])][value] = r
    return groups, skipped


def table(rows: list[dict], setting: str, base: str, ignore: tuple[str, ...] = ()) -> str:
    """The markdown comparison; ValueError (with the fix) when the rows hold nothing to compare."""
    if setting in ignore:
        raise ValueError(f"--ignore {setting} is the setting compared: ignore only the others")
    groups, skipped = pairs(rows, setting, ignore)
    if not groups:
        raise ValueError(f"no row label names {setting}: pass the setting the runs differ in")
    present = sorted({v for seeds in groups.values() for by_value in seeds.values() for v in by_value})
    if base not in present:
        raise ValueError(f"--base {base}: the runs have {setting} = {', '.join(present)}; pass one of them")
    others = [v for v in present if v != base]
    if not others:
        raise ValueError(f"every run has {setting} = {base}: there is nothing to compare it with")
    head = ["algorithm", "mismatch", "other settings", "seed: final / last 5"]
    for v in others:
        head += [f"{v} - {base}: final", "last 5", f"{v} higher (final)"]
    lines = [f"# Paired by seed: {setting} = {base} (base) against {', '.join(others)}", "",
             f"Each seed's final / last-5 normalized return, {base} -> {' / '.join(others)}; differences are "
             f"mean ± sample std over the paired seeds." + (
                 f" Paired across {', '.join(ignore)} (left out of the pairing)." if ignore else ""), "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    per_algo: dict[tuple, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    unpaired = []
    for (algo, mismatch, rest), seeds in sorted(groups.items()):
        cells, diffs = [], defaultdict(list)
        for seed, by_value in sorted(seeds.items()):
            if base not in by_value or not any(v in by_value for v in others):
                unpaired.append(f"{algo} {mismatch} seed {seed} ({', '.join(sorted(by_value))} only)")
                continue
            cells.append(f"{seed}: " + " -> ".join(
                f"{float(by_value[v]['final_normalized']):.2f} / {float(by_value[v]['last5_normalized']):.2f}"
                if v in by_value else "-" for v in [base, *others]))
            for v in others:
                for m in METRICS:
                    if v in by_value:
                        d = float(by_value[v][m]) - float(by_value[base][m])
                        diffs[(v, m)].append(d)
                        per_algo[(algo, v)][m].append(d)
        if not cells:
            continue
        row = [algo, mismatch, rest or "-", "; ".join(cells)]
        for v in others:
            fin = diffs[(v, "final_normalized")]
            row += [_diff_cell(fin), _diff_cell(diffs[(v, "last5_normalized")]),
                    f"{sum(d > 0 for d in fin)} of {len(fin)}"]
        lines.append("| " + " | ".join(row) + " |")
    if not per_algo:
        raise ValueError(f"no seed has runs with both {setting}={base} and another value: "
                         f"run the same seeds with both values")
    lines += ["", "| algorithm | value | final: difference | last 5: difference | higher (final) |",
              "|---|---|---|---|---|"]
    total: dict[tuple, list[float]] = defaultdict(list)
    for (algo, v), ds in sorted(per_algo.items()):
        fin = ds["final_normalized"]
        lines.append(f"| {algo} | {v} | {_diff_cell(fin)} | {_diff_cell(ds['last5_normalized'])} | "
                     f"{sum(d > 0 for d in fin)} of {len(fin)} |")
        for m in METRICS:
            total[(v, m)] += ds[m]
    for v in others:
        fin = total[(v, "final_normalized")]
        lines.append(f"| **all** | {v} | {_diff_cell(fin)} | {_diff_cell(total[(v, 'last5_normalized')])} | "
                     f"{sum(d > 0 for d in fin)} of {len(fin)} |")
    if unpaired:
        lines += ["", "Unpaired (left out): " + "; ".join(unpaired) + "."]
    if skipped:
        lines += ["", f"Rows without {setting} in their label (left out): " + "; ".join(sorted(set(skipped))) + "."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("report", type=Path, help="a folder written by `ailo report` (runs.csv)")
    ap.add_argument("--setting", required=True, help="the setting the runs differ in, as the row labels name it")
    ap.add_argument("--base", required=True, help="the value the others are compared with (the default)")
    ap.add_argument("--ignore", action="append", default=[], metavar="NAME",
                    help="a setting left out of the pairing (one the compared arms cannot depend on); repeatable")
    args = ap.parse_args(argv)
    runs_csv = args.report / "runs.csv"
    if not runs_csv.is_file():
        ap.error(f"{runs_csv} does not exist: pass a folder written by `ailo report`")
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv

    try:
        rows = read_report_csv(runs_csv)
    except AiloError as e:
        ap.error(str(e))
    if missing := [k for k in ("row", "algo", "mismatch", "seed", *METRICS) if rows and k not in rows[0]]:
        ap.error(f"{runs_csv} has no column {missing[0]!r}: pass a report written by `ailo report`")
    try:
        sys.stdout.write(table(rows, args.setting, args.base, tuple(args.ignore)))
    except ValueError as e:
        ap.error(f"{runs_csv}: {e}")


if __name__ == "__main__":
    main()
