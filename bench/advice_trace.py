"""Does the learner's reward grow an action term it never satisfies? AILO's advice, per run, from reports.

For every AILO run of a report (``ailo report``'s ``runs.csv`` and ``curves/``), at each ``--at`` env
step (the first evaluation row at or after it; the last row for a step past the end):

- ``advice``: the curve's ``f_advice``, f_omega's logit at the advisor's mean action minus at the
  learner's, averaged over the expert states (what the learner's reward pays for taking the advice);
- ``gap``: ``advisor_action_gap``, the distance between the two policies' mean actions there;
- ``log-std``: ``advisor_log_std``, the advisor's mean log-std (0 for an advisor frozen at its init).

Each run is classed by its final evaluation: ``gait`` (forward part of the return above
``--gait``), ``falls`` (episodes shorter than ``--full`` steps), ``standing`` (the report's standing
flag) or ``shuffle`` (full-length, forward below ``--gait``, not standing). ``warned``: the first
evaluation at which ``f_advice`` is above ``--warn`` while the learner is still below ``--below``
(normalized), an early sign of a run that stays on the plateau. The summary counts, per report row,
the runs whose last ``advice`` is above ``--advice`` among each class, and the warned runs:

    python bench/advice_trace.py results/hopper_six_seeds/ablation results/hopper_six_seeds/comparison \
        > results/hopper_advisor_std/diagnosis.md
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from advisor_lag import _num  # noqa: E402  (bench/ is not a package)

SIGNALS = (("advice", "f_advice"), ("gap", "advisor_action_gap"), ("log-std", "advisor_log_std"))
CLASSES = ("gait", "shuffle", "standing", "falls")


def outcome(run: dict, gait: float, full: float) -> str:
    """The class of a ``runs.csv`` row by its final evaluation (see the module's docstring)."""
    if _num(run.get("final_forward")) > gait:
        return "gait"
    if _num(run.get("final_length")) < full:
        return "falls"
    return "standing" if str(run.get("standing")).lower() == "true" else "shuffle"


def at_steps(rows: list[dict], steps: list[int]) -> list[dict]:
    """For each of ``steps``, the first evaluation row at or after it (the last row past the end)."""
    rows = [r for r in rows if not math.isnan(_num(r.get("eval_normalized")))]
    if not rows:
        return []
    out = []
    for step in steps:
        out.append(next((r for r in rows if _num(r["env_steps"]) >= step), rows[-1]))
    return out


def warned(rows: list[dict], warn: float, below: float) -> int | None:
    """The env steps of the first evaluation with ``f_advice`` above ``warn`` and the learner's below ``below``."""
    for r in rows:
        if _num(r.get("f_advice")) > warn and _num(r.get("eval_normalized")) < below:
            return int(_num(r["env_steps"]))
    return None


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reports", nargs="+", type=Path, help="folders written by `ailo report` (runs.csv, curves/)")
    ap.add_argument("--at", default="245760,491520,1000000",
                    help="comma-separated env steps to read the signals at (245760,491520,1000000)")
    ap.add_argument("--advice", type=float, default=0.2, help="the advice above which a run is counted (0.2)")
    ap.add_argument("--gait", type=float, default=1500.0, help="forward part above which a run has a gait (1500)")
    ap.add_argument("--full", type=float, default=990.0, help="episode length below which a run falls (990)")
    ap.add_argument("--warn", type=float, default=0.3, help="the advice above which a run is warned (0.3)")
    ap.add_argument("--below", type=float, default=0.5,
                    help="... while the learner's evaluation is below this (normalized; 0.5)")
    args = ap.parse_args(argv)
    try:
        steps = [int(float(x)) for x in args.at.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--at {args.at!r} is not a list of env steps: pass e.g. --at 245760,491520,1000000")
    if not steps or any(s < 0 for s in steps):
        ap.error(f"--at {args.at!r} names no env step: pass e.g. --at 245760,491520,1000000")
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv, report_curves

    runs = []
    for folder in args.reports:
        if not (folder / "runs.csv").is_file():
            ap.error(f"{folder / 'runs.csv'} does not exist: pass folders written by `ailo report`")
        try:
            for r, path in report_curves(folder):
                if r.get("algo") == "ailo":
                    rows = read_report_csv(path)
                    runs.append((folder.name, r, at_steps(rows, steps), warned(rows, args.warn, args.below)))
        except AiloError as e:
            ap.error(str(e))
    if not runs:
        ap.error("no AILO run in these reports: pass reports that hold `ailo` rows")

    head = " | ".join(f"{name} @{s // 1000}k" for s in steps for name, _ in SIGNALS)
    print(f"AILO's advice per run: f_advice, the advisor's action gap and log-std at each env step named "
          f"(the first evaluation at or after it). Class by the final evaluation: gait (forward > "
          f"{args.gait:g}), falls (episode < {args.full:g} steps), standing, else shuffle.\n")
    print(f"| report | mismatch | row | seed | final | forward | class | warned (k) | {head} |")
    print("|" + "---|" * (8 + len(steps) * len(SIGNALS)))
    counts: dict[tuple, dict[str, list[int]]] = defaultdict(lambda: {c: [0, 0] for c in CLASSES})
    warns: dict[tuple, dict[bool, int]] = defaultdict(lambda: {True: 0, False: 0})   # warned runs by "ends in a gait"
    key = lambda t: (t[0], t[1]["mismatch"], t[1]["row"], int(t[1]["seed"]))  # noqa: E731
    for report, r, picked, warn_at in sorted(runs, key=key):
        cls = outcome(r, args.gait, args.full)
        cells = " | ".join(f"{_num(p.get(col)):.2f}" for p in picked for _, col in SIGNALS)
        print(f"| {report} | {r['mismatch']} | {r['row']} | {r['seed']} | {_num(r['final_normalized']):.2f} | "
              f"{_num(r['final_forward']):.0f} | {cls} | {'-' if warn_at is None else warn_at // 1000} | {cells} |")
        last = _num(picked[-1].get("f_advice")) if picked else math.nan
        tally = counts[(report, r["mismatch"], r["row"])][cls]
        tally[0] += last > args.advice
        tally[1] += 1
        warns[(report, r["mismatch"], r["row"])][cls == "gait"] += warn_at is not None
    print(f"\nRuns whose advice at the last step named (@{steps[-1] // 1000}k) is above {args.advice:g}, "
          f"of the runs in each class; and the warned runs (advice above {args.warn:g} while the learner is below "
          f"{args.below:g}) that end with a gait and that do not:\n")
    print("| report | mismatch | row | " + " | ".join(CLASSES) + " | warned: gait | warned: no gait |")
    print("|" + "---|" * (5 + len(CLASSES)))
    for key_, by in sorted(counts.items()):
        cells = " | ".join(f"{a} of {n}" if n else "-" for a, n in (by[c] for c in CLASSES))
        gait_n = by["gait"][1]
        print(f"| {' | '.join(key_)} | {cells} | {warns[key_][True]} of {gait_n} | "
              f"{warns[key_][False]} of {sum(by[c][1] for c in CLASSES) - gait_n} |")


if __name__ == "__main__":
    main()
