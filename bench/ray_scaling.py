"""Does `ailo sweep` use a machine's cores? Env steps/s of one run alone vs two runs at once on Ray.

Both measurements go through `ailo sweep` on a local Ray cluster of 2 CPUs, one CPU per run: first
a grid of one run (the RL oracle on Hopper, no demonstrations needed), then a grid of two (seeds
0 and 1) in a fresh runs folder. Each run's own steps/s is its env steps over its last
`wall_time` (curve.csv), so Ray's start-up is not counted; two at once is the sum of the two.
Run it on an otherwise idle machine.

    python bench/ray_scaling.py --steps 100000 --out results/ray_scaling
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _sweep(tmp: Path, name: str, seeds: list[int], steps: int) -> list[float]:
    runs = tmp / name
    grid = tmp / f"{name}.yaml"
    grid.write_text(json.dumps({"runs": str(runs), "steps": steps, "eval_every": 0, "tasks": {"hopper": {}},
                                "mismatches": ["none"], "algos": ["rl"], "seeds": seeds, "cpus_per_run": 1}))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "ailo.cli.main", "sweep", str(grid)], check=True, env=env, cwd=ROOT)
    print(f"{name}: sweep wall time {time.perf_counter() - t:.1f} s", flush=True)
    rates = []
    for curve in sorted(runs.glob("*/*/curve.csv")):
        last = list(csv.DictReader(open(curve)))[-1]
        rates.append(int(last["env_steps"]) / float(last["wall_time"]))
    return rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--out", type=Path, default=Path("results/ray_scaling"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        one = _sweep(tmp, "one", [0], args.steps)
        two = _sweep(tmp, "two", [0, 1], args.steps)
    res = {"command": " ".join(["python", "bench/ray_scaling.py", *sys.argv[1:]]), "cpus": os.cpu_count(),
           "steps_per_run": args.steps, "one_run_steps_per_s": one[0], "two_runs_steps_per_s": two,
           "two_runs_total_steps_per_s": sum(two), "speedup": sum(two) / one[0]}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ray_scaling.json").write_text(json.dumps(res, indent=2) + "\n")
    (args.out / "ray_scaling.md").write_text(
        f"Command: `{res['command']}` ({res['cpus']} CPUs, local Ray cluster, 1 CPU per run)\n\n"
        "| | env steps/s |\n|---|---|\n"
        f"| one run alone | {one[0]:.0f} |\n"
        + "".join(f"| two at once, run {i} | {r:.0f} |\n" for i, r in enumerate(two))
        + f"| two at once, total | {sum(two):.0f} (**{res['speedup']:.2f}x** one alone) |\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
