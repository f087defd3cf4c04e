"""How hard a continuous-action learner pushes, and how long it lasts, from finished runs.

For each run folder (``ailo train`` or bench/benchmark.py, a task with a bounded Box action space) the
learner's saved policy acts with its mean action in its own l-MDP (the run's task and mismatch) for
``--episodes`` episodes, the env reset with seeds ``--seed``, ``--seed`` + 1, ... Reported per run:

- ``length``, ``return`` and ``forward`` (Gymnasium's ``reward_forward`` summed, where the task reports it):
  the means over the episodes;
- ``|a|``: the mean over steps and action dimensions of ``|a - c| / h``, the action's distance from the
  centre ``c`` of its bounds in half-widths ``h`` (0: the centre, 1: a bound);
- ``saturated``: the share of those entries with ``|a - c| / h`` of at least 0.9.

Beside the runs, one row per (task, mismatch) holds the same numbers for the action at the bounds'
centre on every step (zero torques on the MuJoCo tasks), on the same reset seeds: a learner that falls
sooner than it is doing worse than doing nothing. Rows are grouped by the run's parent folder (one arm)
and algorithm: mean ± sample std (ddof 1) over the runs. ``--out`` writes ``action_probe.md`` and
``action_probe.csv`` there.

    python bench/action_probe.py runs/bco_screen/default/* --out results/hopper_bco_screen
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from probe_io import cell, write_probe  # noqa: E402

SATURATED = 0.9


def episodes(act, env, n: int, seed: int) -> dict:
    """Mean length, return, forward part, |a| and saturated share of ``act(obs) -> applied action``."""
    centre, half = (env.action_space.high + env.action_space.low) / 2.0, (env.action_space.high - env.action_space.low) / 2.0
    lengths, returns, forwards, dist = [], [], [], []
    for k in range(n):
        obs, _ = env.reset(seed=seed + k)
        done, t, ret, fwd = False, 0, 0.0, None
        while not done:
            a = act(obs)
            dist.append(np.abs(a - centre) / half)
            obs, r, term, trunc, info = env.step(a)
            ret, t, done = ret + float(r), t + 1, term or trunc
            if "reward_forward" in info:
                fwd = (fwd or 0.0) + float(info["reward_forward"])
        lengths.append(t)
        returns.append(ret)
        forwards.append(np.nan if fwd is None else fwd)
    d = np.concatenate(dist)
    return {"length": float(np.mean(lengths)), "return": float(np.mean(returns)), "forward": float(np.mean(forwards)),
            "abs_action": float(d.mean()), "saturated": float((d >= SATURATED).mean())}


def _train(run: Path) -> dict:
    try:
        return json.loads((run / "config.json").read_text())["train"]
    except (OSError, ValueError, KeyError) as e:
        raise ValueError(f"{run}/config.json is missing or not a run's settings ({e}): pass run folders "
                         f"written by `ailo train` or bench/benchmark.py") from None


def _env(task: str, mismatch: str, where: Path):
    import gymnasium as gym

    from ailo.tasks import make_env

    env = make_env(task, mismatch)
    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise ValueError(f"{where} is a run of task {task!r}, whose actions are not continuous: pass runs of a "
                         f"task with a Box action space (bench/grid_probe.py reads grid-world runs)")
    return env


def probe_run(run: Path, n: int, seed: int) -> dict:
    from ailo.policy_io import load_policy

    train = _train(run)
    env = _env(train["task"], train.get("mismatch", "none"), run)
    loaded = load_policy(run / "policy")

    def act(obs):
        raw, _ = loaded.policy.act_np(loaded.normalize(obs[None]), None)
        return loaded.policy.applied_np(raw)[0]

    try:
        return {"run": str(run), "arm": run.parent.name, "algo": train["algo"], "task": train["task"],
                "mismatch": train.get("mismatch", "none"), "seed": train["seed"], **episodes(act, env, n, seed)}
    finally:
        env.close()


def probe_centre(task: str, mismatch: str, n: int, seed: int) -> dict:
    env = _env(task, mismatch, Path(task))
    centre = (env.action_space.high + env.action_space.low) / 2.0
    try:
        return {"run": "", "arm": "(centre action)", "algo": "-", "task": task, "mismatch": mismatch, "seed": "-",
                **episodes(lambda obs: centre, env, n, seed)}
    finally:
        env.close()


COLUMNS = ("length", "return", "forward", "abs_action", "saturated")


def table(rows: list[dict]) -> str:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["task"], r["mismatch"], r["arm"], r["algo"]), []).append(r)
    lines = ["| task | mismatch | arm | algo | seeds | length | return | forward | \\|a\\| (of the half-width) "
             f"| saturated (\\|a\\| ≥ {SATURATED}) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for (task, mismatch, arm, algo), rs in groups.items():
        seeds = ", ".join(str(r["seed"]) for r in sorted(rs, key=lambda r: str(r["seed"])))
        lines.append(f"| {task} | {mismatch} | {arm} | {algo} | {seeds} | "
                     + " | ".join(cell([r[k] for r in rs], digits=None) for k in COLUMNS) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1000, help="reset seed of the first episode")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes}: pass 1 or more")
    try:
        rows = [probe_run(r, args.episodes, args.seed) for r in args.runs if (r / "metrics.json").exists()]
        if not rows:
            ap.error("none of the folders is a finished run (no metrics.json): pass run folders")
        rows += [probe_centre(t, m, args.episodes, args.seed)
                 for t, m in dict.fromkeys((r["task"], r["mismatch"]) for r in rows)]
    except ValueError as e:
        ap.error(str(e))
    md = (f"`python bench/action_probe.py {' '.join(str(r) for r in args.runs)}` "
          f"({args.episodes} episodes per run with the mean action, reset seeds {args.seed}-"
          f"{args.seed + args.episodes - 1})\n\n" + table(rows) + "\n")
    print(md)
    if args.out is not None:
        write_probe(args.out, "action_probe", md, rows)


if __name__ == "__main__":
    main()
