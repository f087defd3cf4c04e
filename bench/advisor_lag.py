"""Does AILO's advisor lead its learner off the plateau? From the committed curves of ``ailo report``.

For every AILO run of a report (its ``runs.csv`` and ``curves/``): the env steps at which the
learner's evaluation first reaches ``--level`` (normalized; the plateau's exit), and, over the
evaluations before it, the means of the signals the advisor logs (docs/algorithms/ailo.md):

- ``learner`` / ``advisor``: the learner's and the advisor's closed-loop evaluation (normalized);
- ``ahead``: the share of those evaluations in which the advisor is above the learner by more than
  ``--margin``, the advisor leading, which is what the method needs it to do there;
- ``is_ess``: the effective sample size of the advisor's update weights (share of the rollout);
- ``gap``: the distance between the advisor's and the learner's mean actions at the expert states;
- ``r_red``: r_RED of the learner's transitions, and of the advisor's own (``advisor_red``).

Over the evaluations after ``--late`` env steps (500k): the learner's r_RED and the advisor's
evaluation again (``late r_RED``, ``late advisor``), what each variant holds once it moves.
A run whose learner never reaches the level counts all its evaluations (its exit reads `never`).
Rows are the report's rows (one per setting), each a mean over its seeds (``n``), per-seed exits listed.
``--every-algo`` adds the other algorithms' rows (their exits and learner means; they log no advisor
signals, so those cells read ``-``), to compare when each method leaves the plateau.

    python bench/advisor_lag.py results/hopper_ent6/ablation > results/hopper_ent6/ablation/advisor_lag.md
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SIGNALS = ("eval_normalized", "advisor_normalized", "is_ess", "advisor_action_gap", "red_learner", "advisor_red")


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _mean(rows: list[dict], key: str) -> float:
    vals = [v for v in (_num(r.get(key)) for r in rows) if not math.isnan(v)]
    return statistics.fmean(vals) if vals else math.nan


def run_lag(rows: list[dict], level: float, margin: float, late: int) -> dict:
    """Exit step and pre-exit means of one run's curve rows (those with an evaluation), and the late means."""
    rows = [r for r in rows if not math.isnan(_num(r.get("eval_normalized")))]
    exit_at = next((int(_num(r["env_steps"])) for r in rows if _num(r["eval_normalized"]) >= level), None)
    before = [r for r in rows if exit_at is None or int(_num(r["env_steps"])) < exit_at]
    out = {"exit": exit_at, "evals": len(before)}
    out.update({k: _mean(before, k) for k in SIGNALS})
    after = [r for r in rows if _num(r["env_steps"]) > late]
    out["late_red"], out["late_advisor"] = _mean(after, "red_learner"), _mean(after, "advisor_normalized")
    pairs = [(_num(r["eval_normalized"]), _num(r.get("advisor_normalized"))) for r in before]
    pairs = [(e, a) for e, a in pairs if not math.isnan(a)]
    out["ahead"] = sum(a > e + margin for e, a in pairs) / len(pairs) if pairs else math.nan
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reports", nargs="+", type=Path, help="folders written by `ailo report` (runs.csv, curves/)")
    ap.add_argument("--level", type=float, default=0.6, help="the normalized evaluation that marks the exit (0.6)")
    ap.add_argument("--margin", type=float, default=0.1, help="how far above the learner counts as ahead (0.1)")
    ap.add_argument("--late", type=int, default=500_000, help="env steps after which the late means start (500k)")
    ap.add_argument("--every-algo", action="store_true", help="list every algorithm's runs, not only AILO's")
    args = ap.parse_args(argv)
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv, report_curves

    groups: dict[tuple, list[tuple[int, dict]]] = defaultdict(list)
    for folder in args.reports:
        if not (folder / "runs.csv").is_file():
            ap.error(f"{folder / 'runs.csv'} does not exist: pass folders written by `ailo report`")
        try:
            for r, path in report_curves(folder):
                if r.get("algo") != "ailo" and not args.every_algo:
                    continue
                groups[(folder.name, r["mismatch"], r["row"])].append(
                    (int(r["seed"]), run_lag(read_report_csv(path), args.level, args.margin, args.late)))
        except AiloError as e:
            ap.error(str(e))
    if not groups:
        ap.error("no AILO run in these reports: pass reports that hold `ailo` rows, or add --every-algo")

    print(f"Before the learner's evaluation first reaches {args.level:g} (normalized): means over those "
          f"evaluations, then over seeds. `ahead`: share of them with the advisor more than {args.margin:g} "
          f"above the learner. `late`: means over the evaluations after {args.late // 1000}k env steps.\n")
    print("| report | mismatch | row | n | seed: exit (k steps) | learner | advisor | ahead | is_ess | gap "
          "| r_RED learner | r_RED advisor | late r_RED learner | late advisor |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (report, mismatch, row), runs in sorted(groups.items()):
        runs.sort()
        exits = ", ".join(f"s{seed} " + ("never" if s["exit"] is None else f"{s['exit'] // 1000}") for seed, s in runs)

        def mean(k: str) -> str:
            vals = [s[k] for _, s in runs if not math.isnan(s[k])]
            return f"{statistics.fmean(vals):.3f}" if vals else "-"
        print(f"| {report} | {mismatch} | {row} | {len(runs)} | {exits} | {mean('eval_normalized')} | "
              f"{mean('advisor_normalized')} | {mean('ahead')} | {mean('is_ess')} | {mean('advisor_action_gap')} | "
              f"{mean('red_learner')} | {mean('advisor_red')} | {mean('late_red')} | {mean('late_advisor')} |")


if __name__ == "__main__":
    main()
