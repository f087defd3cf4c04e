"""A screen's reading table from committed runs.csv files, for arms whose runs sit in more than one report.

A screen may reuse a committed arm (checked with ``bench/curve_diff.py``) and run only the rest, so its
default arm's seeds live in two reports. Each ``--arm`` names an arm and one source of its runs:
``NAME=RUNS_CSV@ROW LABEL@MISMATCH[@SEEDS]`` (the row label as the report writes it, e.g.
``i2l (ppo.entropy-target=-6.0)``; SEEDS comma-separated, all when left out). Sources with the same NAME
join into one arm; a run is one (mismatch, seed), so an arm may hold the same seed under several mismatches.
One table row per arm, in the order first named: the seeds, each seed's final normalized return, their mean ±
sample std (ddof 1), each seed's last-5 mean and the arm's mean of them, and each seed's final absolute return,
forward part and episode length. An arm whose runs span several mismatches gets one such row per mismatch
(``NAME @ MISMATCH``) and then a pooled row (``NAME, pooled``: the mean ± std of the final and the mean of the
last-5 over all its runs).

    python bench/screen_table.py \\
        --arm "default=results/hopper_ent6_i2l_rl/runs.csv@i2l (ppo.entropy-target=-6.0)@heavy:2@100,101" \\
        --arm "default=results/hopper_i2l_critic_lr/runs.csv@i2l (critic-lr=0.0001)@heavy:2" \\
        --arm "critic-lr 3e-4=results/hopper_i2l_critic_lr/runs.csv@i2l (critic-lr=0.0003)@heavy:2"

    python bench/screen_table.py \\
        --arm "default=results/hopper_advisor_temp/grid/runs.csv@bco@heavy:2" \\
        --arm "default=results/hopper_advisor_temp/grid/runs.csv@bco@drag:2"

With ``--against NAME`` a reading follows the table: every other arm against that one, per mismatch both hold
and pooled where an arm spans several, by the screens' rule 1: a **lead** if the final mean is above by more
than the larger sample std and the last-5 mean is above too; a **loss** if below by more than the larger std;
otherwise a tie, above or below (a margin past the std whose last-5 mean is not above is a tie too, and says so).
The words are ``bench/ranking.verdict``'s.

Bad input (a file that is not a report's runs.csv, a source that matches no run, one run, i.e. one mismatch and
seed, twice in an arm or in one source) is refused in one line with exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

COLUMNS = ("row", "mismatch", "seed", "final_normalized", "last5_normalized", "final_return", "final_forward",
           "final_length")


def _source(spec: str) -> tuple[str, Path, str, str, set[str] | None]:
    name, sep, rest = spec.partition("=")
    parts = rest.split("@")
    if not sep or not name or len(parts) not in (3, 4) or not all(parts[:3]):
        raise SystemExit(f"error: --arm {spec!r} is not NAME=RUNS_CSV@ROW LABEL@MISMATCH[@SEEDS]: "
                         f"e.g. 'default=results/x/runs.csv@gaifo@heavy:2@100,101'")
    seeds = {s.strip() for s in parts[3].split(",")} if len(parts) == 4 else None
    return name, Path(parts[0]), parts[1], parts[2], seeds


def _rows(path: Path) -> list[dict]:
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv

    try:
        rows = read_report_csv(path)
    except AiloError as e:
        raise SystemExit(f"error: {e}") from None
    missing = [c for c in COLUMNS if rows and c not in rows[0]]
    if missing:
        raise SystemExit(f"error: {path} lacks {', '.join(missing)}: pass a report's runs.csv (ailo report)")
    return rows


def arms(specs: list[str]) -> dict[str, list[dict]]:
    """``{arm name: its runs.csv rows}`` from ``--arm`` specs, by mismatch (in the order first named), then seed."""
    out: dict[str, list[dict]] = {}
    order: dict[str, int] = {}
    for spec in specs:
        name, path, label, mismatch, seeds = _source(spec)
        got = [r for r in _rows(path) if r["row"] == label and r["mismatch"] == mismatch
               and (seeds is None or r["seed"] in seeds)]
        if not got or (seeds is not None and len({r["seed"] for r in got}) < len(seeds)):
            raise SystemExit(f"error: {path} has no run {label!r} under {mismatch}"
                             + (f" for every seed of {','.join(sorted(seeds))}" if seeds else "")
                             + ": check the row label and mismatch against its runs.csv")
        repeated = sorted({r["seed"] for r in got if sum(g["seed"] == r["seed"] for g in got) > 1})
        if repeated:
            raise SystemExit(f"error: {path} has run {label!r} under {mismatch} twice for seed {repeated[0]}: "
                             f"pass a report that holds each run once")
        rows = out.setdefault(name, [])
        twice = {(r["mismatch"], r["seed"]) for r in rows} & {(r["mismatch"], r["seed"]) for r in got}
        if twice:
            raise SystemExit(f"error: arm {name!r} has seed {min(twice)[1]} under {mismatch} from two sources: name "
                             f"the seeds each source gives (@SEEDS)")
        order.setdefault(mismatch, len(order))
        rows.extend(got)
        rows.sort(key=lambda r: (order[r["mismatch"]], int(r["seed"])))
    return out


def table(groups: dict[str, list[dict]]) -> str:
    from ailo.stages.report import stats

    head = ("| arm | seeds | final | mean ± std | last 5 (mean) | return | forward | episode length |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]

    def summary(rows: list[dict]) -> tuple[str, str]:
        mean, std, _ = stats([float(r["final_normalized"]) for r in rows])
        last5 = stats([float(r["last5_normalized"]) for r in rows])[0]
        return f"{mean:.3f} ± {'-' if std is None else f'{std:.3f}'}", f"{last5:.3f}"

    def each(runs: list[dict], col: str, digits: int) -> str:
        return " / ".join(f"{float(r[col]):,.{digits}f}" for r in runs)

    for name, rows in groups.items():
        mismatches = list(dict.fromkeys(r["mismatch"] for r in rows))
        for mismatch in mismatches:
            runs = [r for r in rows if r["mismatch"] == mismatch]
            final, last5 = summary(runs)
            label = name if len(mismatches) == 1 else f"{name} @ {mismatch}"
            lines.append(f"| {label} | {' / '.join(r['seed'] for r in runs)} | {each(runs, 'final_normalized', 3)} | "
                         f"{final} | {each(runs, 'last5_normalized', 3)} ({last5}) | {each(runs, 'final_return', 0)} | "
                         f"{each(runs, 'final_forward', 0)} | {each(runs, 'final_length', 0)} |")
        if len(mismatches) > 1:
            final, last5 = summary(rows)
            lines.append(f"| {name}, pooled | {len(rows)} runs | | {final} | ({last5}) | | | |")
    return "\n".join(lines)


def _read(arm: list[dict], base: list[dict]) -> tuple[float, float | None, float, str]:
    """(final difference, larger std, last-5 difference, rule 1's word) of ``arm`` against ``base``."""
    from ailo.stages.report import stats
    from ranking import larger_std, verdict

    a, sa, _ = stats([float(r["final_normalized"]) for r in arm])
    b, sb, _ = stats([float(r["final_normalized"]) for r in base])
    d5 = stats([float(r["last5_normalized"]) for r in arm])[0] - stats([float(r["last5_normalized"]) for r in base])[0]
    larger = larger_std(sa, sb)
    word = verdict(a - b, larger)
    if word == "lead" and not d5 > 0:
        word = "tie (above; last 5 not above)"
    return a - b, larger, d5, word


def reading(groups: dict[str, list[dict]], against: str) -> str:
    """Rule 1's reading of every arm but ``against`` against it: per mismatch both hold, then pooled."""
    base = groups[against]
    lines = ["| arm | against | where | runs | final difference | larger std | last-5 difference | reading |",
             "|---|---|---|---|---|---|---|---|"]
    for name, rows in groups.items():
        if name == against:
            continue
        mismatches = [m for m in dict.fromkeys(r["mismatch"] for r in rows) if any(b["mismatch"] == m for b in base)]
        parts = [(m, [r for r in rows if r["mismatch"] == m], [b for b in base if b["mismatch"] == m])
                 for m in mismatches]
        if len(parts) > 1:
            parts.append(("pooled", [r for _, a, _ in parts for r in a], [b for _, _, bb in parts for b in bb]))
        if not parts:
            lines.append(f"| {name} | {against} | - | - | | | | no mismatch in common |")
        for where, a, b in parts:
            diff, larger, d5, word = _read(a, b)
            std = "-" if larger is None else f"{larger:.3f}"
            lines.append(f"| {name} | {against} | {where} | {len(a)} vs {len(b)} | {diff:+.3f} | {std} | {d5:+.3f} | "
                         f"{word} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arm", action="append", required=True, help="NAME=RUNS_CSV@ROW LABEL@MISMATCH[@SEEDS]")
    p.add_argument("--against", metavar="NAME", help="read every other arm against this one by rule 1")
    args = p.parse_args(argv)
    try:
        groups = arms(args.arm)
        if args.against is not None and args.against not in groups:
            raise SystemExit(f"error: --against {args.against!r} is not an arm: name one of "
                             f"{', '.join(groups)}")
        if args.against is not None and len(groups) < 2:
            raise SystemExit("error: --against needs a second arm to read against it: add an --arm")
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    print(table(groups))
    if args.against is not None:
        print()
        print(reading(groups, args.against))
    return 0


if __name__ == "__main__":
    sys.exit(main())
