"""The mismatch-degree ablation (the paper's Fig. 4): final normalized return against the mismatch ratio.

Reads the ``runs.csv`` of one or more ``ailo report`` folders (every run is a row: task, mismatch,
algorithm, seed, final and last-5 returns), keeps the ablation's task, algorithms and seeds
(``paper/params.yaml``'s ``ablation``), and puts each run on one of two sweeps: the mass ratio
(``heavy:k``) and the friction/damping ratio (``drag:k``); ``none`` is ratio 1 on both. Writes
``ablation.csv`` / ``ablation.md`` (mean and sample std over seeds of every point, absolute returns and the
forward-progress part beside the normalized ones) and ``ablation.png``.

    python bench/ablation_plot.py results/ablation_walker/runs.csv results/walker/runs.csv --out results/ablation_walker
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ABLATION = yaml.safe_load((ROOT / "paper" / "params.yaml").read_text())["ablation"]
#: mismatch kind -> the sweep it belongs to and the axis label
SWEEPS = {"heavy": "mass ratio (heavy:k)", "drag": "friction/damping ratio (drag:k)"}
NAMES = {"ailo": "AILO", "gaifo": "GAIfO"}
FIELDS = ["final_normalized", "last5_normalized", "final_return", "final_forward"]


def points(rows: list[dict], task: str, algos: list[str], seeds: list[int]) -> dict:
    """(sweep, ratio, algo) -> {field: [per-seed values]}, one value per (seed, mismatch) run."""
    from ailo.tasks import parse_mismatch

    seen: dict = {}
    for r in rows:
        if r["task"] != task or r["algo"] not in algos or int(r["seed"]) not in seeds:
            continue
        terms = parse_mismatch(r["mismatch"]).terms
        if len(terms) > 1:
            continue
        kind, ratio = terms[0] if terms else ("none", 1.0)
        sweeps = list(SWEEPS) if kind == "none" or ratio == 1.0 else [kind]
        for sweep in sweeps:
            if sweep not in SWEEPS:
                continue
            key = (sweep, float(ratio), r["algo"])
            # the same run listed by two reports counts once
            seen.setdefault(key, {})[int(r["seed"])] = {f: float(r[f]) for f in FIELDS}
    return {k: {f: [v[s][f] for s in sorted(v)] for f in FIELDS} | {"seeds": sorted(v)} for k, v in seen.items()}


def _ms(xs: list[float]) -> tuple[float, float]:
    """Mean and sample std (ddof 1, NaN for one seed) by the report's own :func:`ailo.stages.report.stats`."""
    from ailo.stages.report import stats

    mean, std, _ = stats(xs)
    return mean, (float("nan") if std is None else std)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs_csv", nargs="+", type=Path, help="runs.csv of `ailo report` folders")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    from ailo.errors import AiloError
    from ailo.stages.report import read_report_csv

    try:
        rows = [r for p in args.runs_csv for r in read_report_csv(p)]
    except AiloError as e:
        ap.error(str(e))
    pts = points(rows, ABLATION["task"], ABLATION["algos"], [int(s) for s in ABLATION["seeds"]])
    if not pts:
        sys.exit(f"no {ABLATION['task']} run of {ABLATION['algos']} in {', '.join(map(str, args.runs_csv))}")
    args.out.mkdir(parents=True, exist_ok=True)
    keys = sorted(pts)
    with (args.out / "ablation.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sweep", "ratio", "algo", "seeds"] + [f"{f}_{s}" for f in FIELDS for s in ("mean", "std")])
        for k in keys:
            p = pts[k]
            w.writerow([k[0], k[1], k[2], " ".join(map(str, p["seeds"]))]
                       + [f"{x:.6g}" for f in FIELDS for x in _ms(p[f])])
    lines = [f"# Mismatch-degree ablation: {ABLATION['task']}, {' vs '.join(ABLATION['algos'])}", "",
             "Final evaluation at 1M env steps (10 episodes), mean ± sample std (ddof 1) over seeds; normalized = "
             "return / expert return; forward = the forward-progress part of the return (`reward_forward`, summed).",
             ""]
    for sweep, label in SWEEPS.items():
        lines += [f"## {label}", "", "| ratio | algorithm | seeds | final normalized | last 5 normalized | final return "
                  "| forward part |", "|---|---|---|---|---|---|---|"]
        for k in keys:
            if k[0] != sweep:
                continue
            p = pts[k]
            cells = []
            for f, fmt in zip(FIELDS, ("{:.2f} ± {:.2f}", "{:.2f} ± {:.2f}", "{:,.0f} ± {:,.0f}", "{:,.0f} ± {:,.0f}")):
                cells.append(fmt.format(*_ms(p[f])))
            lines.append(f"| {k[1]:g} | {k[2]} | {len(p['seeds'])} | " + " | ".join(cells) + " |")
        lines.append("")
    (args.out / "ablation.md").write_text("\n".join(lines))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SWEEPS), figsize=(10, 4), sharey=True)
    for ax, (sweep, label) in zip(axes, SWEEPS.items()):
        for algo in ABLATION["algos"]:
            ks = sorted(k for k in keys if k[0] == sweep and k[2] == algo)
            if not ks:
                continue
            ms = [_ms(pts[k]["final_normalized"]) for k in ks]
            ax.errorbar([k[1] for k in ks], [m for m, _ in ms], yerr=[0 if math.isnan(s) else s for _, s in ms],
                        marker="o", capsize=3, label=NAMES.get(algo, algo))
            for k in ks:
                ax.scatter([k[1]] * len(pts[k]["seeds"]), pts[k]["final_normalized"], s=8, alpha=0.4, color="gray")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("final normalized return")
    axes[0].legend()
    fig.suptitle(f"{ABLATION['task']}: mismatch degree (mean ± std over seeds {ABLATION['seeds']}; dots: runs)")
    fig.tight_layout()
    fig.savefig(args.out / "ablation.png", dpi=110)
    print((args.out / "ablation.md").read_text())


if __name__ == "__main__":
    main()
