"""A report's table (``ailo report ... --out DIR`` writes ``DIR/table.csv``) beside the AILO paper's.

One row per mismatch and algorithm: the final evaluation and the last-5 mean (normalized, mean ±
sample std over seeds, seed count), the absolute final return, its forward-progress part, how many
seeds only survive, and the paper's figure (its Tables 3-4: mean over 6 seeds, normalized by its
own expert) where the mismatch is the paper's (heavy:2, drag:2, light:0.5; another factor is a row
of its own, with no paper figure). Then, per mismatch, the best baseline and whether AILO's
difference to it is larger than the spread over seeds (the larger of the two sample stds), the only
case in which it is ranked (a cell with one seed has no spread and is not ranked).

    python bench/paper_table.py results/hopper/table.csv > results/hopper/paper_table.md
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ranking import larger_std, verdict  # noqa: E402  (bench/ is not a package; the one larger-std rule)

#: :func:`ranking.verdict`'s readings in this table's words.
WORDS = {"lead": "beats", "loss": "loses to", "tie (above)": "ties with", "tie (below)": "ties with"}

#: The paper's normalized returns (Tables 3 and 4): task -> mismatch -> algorithm -> value.
PAPER = {
    "hopper": {
        "heavy": {"gaifo": 0.44, "vail": 0.50, "i2l": 0.67, "bco": 0.10, "ailo": 0.67, "rl": 0.65},
        "drag": {"gaifo": 0.79, "vail": 0.78, "i2l": 0.78, "bco": 0.09, "ailo": 0.77, "rl": 0.76},
        "light": {"gaifo": 0.70, "vail": 0.75, "i2l": 0.70, "bco": 0.11, "ailo": 0.84, "rl": 0.86},
    },
    "halfcheetah": {
        "heavy": {"gaifo": 0.34, "vail": 0.49, "i2l": 0.59, "bco": 0.28, "ailo": 0.57, "rl": 0.67},
        "drag": {"gaifo": 0.41, "vail": 0.65, "i2l": 0.80, "bco": 0.47, "ailo": 0.82, "rl": 1.06},
        "light": {"gaifo": 0.52, "vail": 0.31, "i2l": 0.48, "bco": 0.09, "ailo": 0.63, "rl": 0.78},
    },
    "walker": {
        "heavy": {"gaifo": 0.13, "vail": 0.34, "i2l": 0.56, "bco": 0.03, "ailo": 0.50, "rl": 0.72},
        "drag": {"gaifo": 0.50, "vail": 0.78, "i2l": 0.64, "bco": 0.04, "ailo": 0.78, "rl": 1.13},
        "light": {"gaifo": 0.86, "vail": 0.81, "i2l": 0.76, "bco": 0.04, "ailo": 0.81, "rl": 0.93},
    },
    "ant": {
        "heavy": {"gaifo": 0.69, "vail": 0.55, "i2l": 0.48, "bco": 0.73, "ailo": 0.65, "rl": 1.04},
        "drag": {"gaifo": 0.09, "vail": 0.14, "i2l": 0.17, "bco": 0.02, "ailo": 0.19, "rl": 0.83},
        "light": {"gaifo": 0.03, "vail": 0.02, "i2l": 0.13, "bco": 0.06, "ailo": 0.02, "rl": 0.75},
    },
    "humanoid": {
        "heavy": {"gaifo": 0.06, "vail": 0.06, "i2l": 0.07, "bco": 0.02, "ailo": 0.07, "rl": 0.48},
        "drag": {"gaifo": 0.57, "vail": 0.65, "i2l": 0.33, "bco": 0.01, "ailo": 0.78, "rl": 0.71},
        "light": {"gaifo": 0.18, "vail": 0.15, "i2l": 0.45, "bco": 0.01, "ailo": 0.26, "rl": 0.32},
    },
}
#: The paper's mismatch kinds, in its tables' order (each at the library's default factor).
PAPER_KINDS = ("heavy", "drag", "light")
ORDER = ["ailo", "gaifo", "vail", "i2l", "bco", "rl"]
BASELINES = ["gaifo", "vail", "i2l", "bco"]


def _f(v: str) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(x) else x


def _cell(mean, std, digits=2) -> str:
    if mean is None:
        return "-"
    return f"{mean:,.{digits}f}" + (f" ± {std:,.{digits}f}" if std is not None else "")


def _paper_kind(mismatch: str) -> str:
    """``heavy``, ``drag`` or ``light`` where ``mismatch`` is that kind alone at the paper's factor
    (the library's default); else the mismatch as written, which has no paper value beside it."""
    from ailo.tasks import MISMATCH_DEFAULTS, parse_mismatch

    terms = parse_mismatch(mismatch).terms
    if len(terms) == 1 and terms[0][0] in PAPER_KINDS and terms[0][1] == MISMATCH_DEFAULTS[terms[0][0]]:
        return terms[0][0]
    return mismatch


def _order(label: str) -> tuple:
    """The paper's kinds in its order, each before its other factors; then anything else."""
    kind = label.partition(":")[0]
    return (PAPER_KINDS.index(kind) if kind in PAPER_KINDS else len(PAPER_KINDS), label)


def main(path: str) -> None:
    from ailo.stages.report import read_report_csv

    rows = read_report_csv(path)
    by = {}
    for r in rows:
        by[(r["task"], _paper_kind(r["mismatch"]), r["algo"])] = r
    out = ["| mismatch | algo | seeds | final normalized | last 5 normalized | final return | forward part | "
           "only survives | paper |", "|---|---|---|---|---|---|---|---|---|"]
    verdicts = []
    for task, mm in sorted({(t, m) for t, m, _ in by}, key=lambda x: (x[0], *_order(x[1]))):
        for algo in ORDER:
            r = by.get((task, mm, algo))
            if r is None:
                continue
            paper = PAPER.get(task, {}).get(mm, {}).get(algo)
            out.append(f"| {mm} | {algo} | {r['seeds']} | "
                       f"{_cell(_f(r['final_normalized_mean']), _f(r['final_normalized_std']))} | "
                       f"{_cell(_f(r['last5_normalized_mean']), _f(r['last5_normalized_std']))} | "
                       f"{_cell(_f(r['final_return_mean']), _f(r['final_return_std']), 0)} | "
                       f"{_cell(_f(r['forward_mean']), _f(r['forward_std']), 0)} | "
                       f"{r['only_survives'] or 0} of {r['seeds']} | {paper if paper is not None else '-'} |")
        a = by.get((task, mm, "ailo"))
        base = [by[(task, mm, b)] for b in BASELINES if (task, mm, b) in by]
        if a is None or not base:
            continue
        best = max(base, key=lambda r: _f(r["final_normalized_mean"]) or -1)
        am, bm = _f(a["final_normalized_mean"]), _f(best["final_normalized_mean"])
        spread = larger_std(_f(a["final_normalized_std"]), _f(best["final_normalized_std"]))
        diff = am - bm
        word = WORDS[verdict(diff, spread)]
        if min(int(a["seeds"]), int(best["seeds"])) < 2:
            word = "is not ranked (one seed: no spread) against"
        spread_text = "none" if spread is None else f"{spread:.2f}"   # a one-run arm has no std of its own
        verdicts.append(f"- {task} {mm}: AILO {am:.2f} {word} the best baseline, {best['algo']} {bm:.2f} "
                        f"(difference {diff:+.2f}, spread {spread_text}; seeds {a['seeds']} and {best['seeds']})")
    print("\n".join(out))
    print()
    print("\n".join(verdicts))


if __name__ == "__main__":
    from ailo.errors import AiloError

    if len(sys.argv) != 2:
        print("usage: python bench/paper_table.py REPORT/table.csv", file=sys.stderr)
        sys.exit(2)
    try:
        main(sys.argv[1])
    except AiloError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
