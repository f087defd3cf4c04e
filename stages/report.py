"""Stage ``report``: a table and learning curves from training runs.

Input: run folders written by ``ailo train`` (each with ``metrics.json`` and ``curve.csv``).
Output folder (other files in it are left alone; each output file is replaced atomically):
``report.md`` / ``table.csv`` (final normalized returns per task, mismatch, algorithm and
variant, mean +- std over seeds), one ``curves_<task>_<mismatch>.png`` per setting (evaluation
episodes with the mean action on separate seeds, mean and spread over seeds) and ``summary.json``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ailo.checkpoint import atomic_files, write_json
from ailo.errors import AiloError

ALGO_ORDER = ["gaifo", "vail", "i2l", "bco", "ailo", "rl"]
#: Evaluations averaged for the "last evaluations" column.
LAST_K = 5


def _read_run(folder: Path) -> dict:
    metrics_path, curve_path = folder / "metrics.json", folder / "curve.csv"
    if not metrics_path.is_file() or not curve_path.is_file():
        raise AiloError(f"{folder} is not a finished training run (no metrics.json/curve.csv): pass folders "
                        f"written by `ailo train`")
    metrics = json.loads(metrics_path.read_text())
    rows = list(csv.DictReader(io.StringIO(curve_path.read_text())))
    return {"folder": str(folder), "metrics": metrics, "rows": rows, "settings": _settings(folder)}


def _settings(folder: Path) -> dict:
    """What a run was trained with, apart from its task, mismatch, algorithm and seed: its PPO
    settings, step budget and algorithm settings (from ``config.json``; {} if there is none)."""
    try:
        conf = json.loads((folder / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    train = conf.get("train", {})
    flat = {"steps": train.get("steps")}
    flat.update({f"ppo.{k}": v for k, v in (train.get("ppo") or {}).items() if k != "env_workers"})  # no effect
    flat.update({k.replace("_", "-"): v for k, v in (conf.get("algo_params") or {}).items()})
    return {k: json.dumps(v) for k, v in flat.items()}


def _variants(data: list[dict]) -> dict[str, str]:
    """A label per run: the settings in which its variant differs from the other runs of its
    (task, mismatch, algorithm); "" where all of them share one variant. Runs are averaged only
    within one variant, so seeds are never mixed with a change of settings."""
    by_algo: dict[tuple, list[dict]] = defaultdict(list)
    for d in data:
        m = d["metrics"]
        by_algo[(m["task"], m["mismatch"], m["algo"])].append(d)
    labels = {}
    for ds in by_algo.values():
        keys = sorted({k for d in ds for k in d["settings"]})
        differ = [k for k in keys if len({d["settings"].get(k) for d in ds}) > 1]
        for d in ds:
            labels[d["folder"]] = ", ".join(f"{k}={d['settings'].get(k, '-')}" for k in differ)
    return labels


def _series(rows: list[dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for r in rows:
        v = r.get(key, "")
        if v not in ("", None) and not math.isnan(float(v)):
            xs.append(float(r["env_steps"]))
            ys.append(float(v))
    return np.array(xs), np.array(ys)


def _last_evals(rows: list[dict], k: int = LAST_K) -> float | None:
    """Mean of the last ``k`` evaluations of a run (a less noisy read of where it ended)."""
    _, ys = _series(rows, "eval_normalized")
    return float(ys[-k:].mean()) if len(ys) else None


def _fmt(vals: list[float]) -> str:
    vals = [v for v in vals if v is not None and not math.isnan(v)]
    if not vals:
        return "-"
    return f"{np.mean(vals):.2f} ± {np.std(vals):.2f}" if len(vals) > 1 else f"{vals[0]:.2f}"


def report(runs: list[str | Path], out: str | Path, title: str = "ailo report") -> dict:
    runs = [Path(r) for r in runs]
    if not runs:
        raise AiloError("no runs given: pass the --out folders of `ailo train`")
    data = [_read_run(r) for r in runs]
    labels = _variants(data)
    groups: dict[tuple, list[dict]] = defaultdict(list)
    base: dict[str, str] = {}   # row name ("ailo" or "ailo (<differing settings>)") -> algorithm
    for d in data:
        m = d["metrics"]
        name = m["algo"] + (f" ({labels[d['folder']]})" if labels[d["folder"]] else "")
        base[name] = m["algo"]
        groups[(m["task"], m["mismatch"], name)].append(d)
    settings = sorted({(t, mm) for t, mm, _ in groups})
    algos = sorted(base, key=lambda a: (ALGO_ORDER.index(base[a]) if base[a] in ALGO_ORDER else 99, a))

    table_rows = []
    for t, mm in settings:
        for a in algos:
            g = groups.get((t, mm, a))
            if not g:
                continue
            ms = [d["metrics"] for d in g]
            table_rows.append({
                "task": t, "mismatch": mm, "algo": a, "seeds": len(g),
                "env_steps": int(np.mean([m["env_steps"] for m in ms])),
                "eval_normalized": [m.get("final_eval_normalized") for m in ms],
                "eval_normalized_last": [_last_evals(d["rows"]) for d in g],
                "advisor_normalized": [m.get("final_advisor_normalized") for m in ms],
                "train_normalized_last10": [m.get("train_normalized_last10") for m in ms],
            })

    md = [f"# {title}", "",
          "Normalized return = learner's mean episodic return in the l-MDP / expert's mean return in the e-MDP.",
          "`eval` = 10 separate episodes with the mean action on evaluation seeds at the end of training;",
          f"`last {LAST_K} evals` = the mean of each run's last {LAST_K} evaluations (the final one included);",
          "`train (last 10 it.)` = the stochastic training episodes of the last 10 iterations.",
          "With several seeds: mean ± std over seeds. Runs that differ in more than the seed are separate rows,",
          "labelled with the settings that differ.", "",
          f"| task | mismatch | algo | seeds | env steps | eval normalized | last {LAST_K} evals | "
          "train normalized (last 10 it.) | advisor (eval) |",
          "|---|---|---|---|---|---|---|---|---|"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["task", "mismatch", "algo", "seeds", "env_steps", "eval_normalized_mean", "eval_normalized_std",
                f"eval_normalized_last{LAST_K}_mean", "train_normalized_last10_mean", "advisor_normalized_mean"])
    for r in table_rows:
        adv = _fmt([v for v in r["advisor_normalized"] if v is not None]) if base[r["algo"]] == "ailo" else ""
        md.append(f"| {r['task']} | {r['mismatch']} | {r['algo']} | {r['seeds']} | {r['env_steps']:,} | "
                  f"{_fmt(r['eval_normalized'])} | {_fmt(r['eval_normalized_last'])} | "
                  f"{_fmt(r['train_normalized_last10'])} | {adv} |")
        ev = [v for v in r["eval_normalized"] if v is not None]
        tr = [v for v in r["train_normalized_last10"] if v is not None]
        ad = [v for v in r["advisor_normalized"] if v is not None]
        la = [v for v in r["eval_normalized_last"] if v is not None]
        w.writerow([r["task"], r["mismatch"], r["algo"], r["seeds"], r["env_steps"],
                    f"{np.mean(ev):.4f}" if ev else "", f"{np.std(ev):.4f}" if ev else "",
                    f"{np.mean(la):.4f}" if la else "",
                    f"{np.mean(tr):.4f}" if tr else "", f"{np.mean(ad):.4f}" if ad else ""])

    figures = {}
    out = Path(out)
    with atomic_files(out) as tmp:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        for t, mm in settings:
            fig, ax = plt.subplots(figsize=(6, 4))
            for i, a in enumerate(algos):
                colour = plt.get_cmap("tab10")(i % 10)   # one colour per algorithm; AILO's advisor dotted in it
                g = groups.get((t, mm, a))
                if not g:
                    continue
                for key, style, label in (("eval_normalized", "-", a), ("advisor_normalized", ":", f"{a} advisor")):
                    curves = [_series(d["rows"], key) for d in g]
                    curves = [c for c in curves if len(c[0])]
                    if not curves:
                        continue
                    n = min(len(c[0]) for c in curves)
                    x = curves[0][0][:n]
                    ys = np.stack([c[1][:n] for c in curves])
                    ax.plot(x, ys.mean(0), style, color=colour, label=label)
                    if len(curves) > 1:
                        ax.fill_between(x, ys.min(0), ys.max(0), alpha=0.2 if style == "-" else 0.08, color=colour)
            ax.set_xlabel("env steps (l-MDP)")
            ax.set_ylabel("normalized return (evaluation)")
            ax.set_title(f"{t} ({mm})")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
            fig.tight_layout()
            name = f"curves_{t}_{mm.replace(':', '-').replace('+', '_')}.png"
            fig.savefig(tmp / name, dpi=110)
            plt.close(fig)
            figures[f"{t}/{mm}"] = name
        md += ["", *[f"![{k}]({v})" for k, v in figures.items()]]
        (tmp / "report.md").write_text("\n".join(md) + "\n")
        (tmp / "table.csv").write_text(buf.getvalue())
        summary = {"runs": [d["folder"] for d in data], "rows": table_rows, "figures": figures}
        write_json(tmp / "summary.json", summary)
    return summary
