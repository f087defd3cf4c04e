"""Summarize an expert run for results/: metrics, curve, a learning-curve PNG and the 10-episode check
against the task's bar (``BARS``).

    python bench/expert_summary.py --run runs/expert_hopper_C --demos runs/demos_hopper.h5 \\
        --red runs/red_hopper --out results/expert_hopper
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: task -> (this project's bar for an expert, the AILO paper's expert return)
BARS = {"hopper": (3000, 3675), "halfcheetah": (4500, 6441), "walker": (3400, 4829), "ant": (3500, 5765),
        "humanoid": (4000, 9678)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--demos", type=Path, default=None)
    ap.add_argument("--red", type=Path, default=None)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--episodes", type=int, default=10)
    args = ap.parse_args()
    from ailo.stages.evaluate import evaluate

    args.out.mkdir(parents=True, exist_ok=True)
    shutil.copy(args.run / "metrics.json", args.out / "train_metrics.json")
    shutil.copy(args.run / "curve.csv", args.out / "curve.csv")
    shutil.copy(args.run / "config.json", args.out / "config.json")
    ev = evaluate(args.run / "best_policy", episodes=args.episodes, seed=0)
    (args.out / "evaluation.json").write_text(json.dumps(ev, indent=2) + "\n")
    rows = list(csv.DictReader(open(args.run / "curve.csv")))
    evals = [(int(r["env_steps"]), float(r["eval_return"])) for r in rows if r.get("eval_return")]
    task = ev["task"]
    bar, paper = BARS[task]
    first = next((s for s, v in evals if v >= bar), None)
    summary = {"task": task, "bar": bar, "paper_expert_return": paper,
               "evaluation_of_best_policy": {k: ev[k] for k in ("return_mean", "return_std", "episodes", "forward_mean")
                                             if k in ev},
               "meets_bar": ev["return_mean"] >= bar,
               "first_eval_at_or_above_bar_env_steps": first,
               "best_policy_env_steps": json.loads((args.run / "best_policy" / "policy.json").read_text())
               ["state"]["meta"]["env_steps"],
               "total_env_steps": int(rows[-1]["env_steps"]), "wall_time_s": float(rows[-1]["wall_time"])}
    if args.demos is not None:
        from ailo.demos import read_demos

        d = read_demos(args.demos)
        summary["demos"] = {"transitions": len(d), "rollouts": d.n_rollouts, "expert_return_mean": d.expert_return_mean,
                            "expert_return_std": d.expert_return_std}
    if args.red is not None:
        summary["red"] = json.loads((args.red / "summary.json").read_text())
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    tr = [(int(r["env_steps"]), float(r["train_return"])) for r in rows if r["train_return"] not in ("", "nan")]
    ax.plot(*zip(*tr), alpha=0.4, label="training episodes (stochastic)")
    ax.plot(*zip(*evals), "o-", ms=3, label="evaluation (mean action, 5 episodes)")
    ax.axhline(bar, color="k", ls=":", lw=1, label=f"bar: {bar}")
    ax.axhline(paper, color="r", ls=":", lw=1, label=f"paper's expert: {paper}")
    ax.set_xlabel("env steps")
    from ailo.tasks import get_task

    ax.set_ylabel(f"return ({get_task(task).env_id})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out / "learning_curve.png", dpi=110)
    print(json.dumps(summary, indent=2)[:1500])


if __name__ == "__main__":
    main()
