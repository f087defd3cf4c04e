"""What the learner and the advisor do in the grid world without diagonal moves, from finished runs.

The expert walks the main diagonal of the grid from ``(0, 0)`` to the goal ``(n-1, n-1)``; the learner's
l-MDP has no diagonal moves, so it can reach the goal only along a staircase. For each run folder
(``ailo train --task grid --mismatch nodiag`` or bench/benchmark.py) this reports:

- ``success``: the fraction of ``--episodes`` episodes with the learner's sampled actions that reach the
  goal (the grid's normalized return); ``greedy``: whether its most likely action does (1 or 0);
- ``length``: the mean episode length (the time limit where the goal is not reached; 2(n-1) is the
  shortest path);
- ``coverage``: the fraction of the expert's cells after the start, ``(1,1)`` to ``(n-1,n-1)``, that an
  episode visits, averaged over the episodes (a staircase along the diagonal visits all of them);
- ``still``: the share of all the episodes' steps on which the agent's cell does not change (a diagonal
  move without diagonal moves, or a move into the grid's edge): a learner paid for the cell it is on,
  not for moving, can stand still on a paid cell;
- ``learner right moves`` and, for AILO runs, ``advisor right moves``: the probability the policy puts,
  at the expert cells ``(i, i)``, ``i < n-1``, on the moves E and N, the two that land one step from the
  next expert cell (the optimum of the advisor's objective, Eq. 4); 2/8 for a uniform policy (2/4 under
  ``axis``, whose learner has the four axis moves only).

Rows are grouped by the run's parent folder (one arm of a grid) and algorithm: mean ± sample std
(ddof 1) over the runs of a group. ``--out`` writes ``grid_probe.md`` and ``grid_probe.csv`` there.

    python bench/grid_probe.py runs/grid/default/* runs/grid/frozen/* --out results/grid_advisor
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from probe_io import cell, write_probe  # noqa: E402

#: indices of the moves E and N in ailo.gridworld.MOVES
RIGHT_MOVES = (0, 1)


def rollouts(loaded, env, episodes: int, rng: np.random.Generator | None) -> dict:
    """Success, length and expert-cell coverage of ``loaded`` (an :class:`ailo.policy_io.LoadedPolicy`)
    over ``episodes`` episodes (``rng`` None: the most likely action, one episode suffices)."""
    n = env.size
    expert_cells = {(i, i) for i in range(1, n)}
    succ, lengths, cover, still = [], [], [], 0
    for _ in range(episodes):
        obs, _ = env.reset()
        seen, done, t = set(), False, 0
        while not done and t < env.max_episode_steps:
            act, _ = loaded.policy.act_np(loaded.normalize(obs[None]), rng)
            before = env.pos.copy()
            obs, _, done, _, _ = env.step(int(act[0]))
            still += int((env.pos == before).all())
            seen.add((int(env.pos[0]), int(env.pos[1])))
            t += 1
        succ.append(float(done))
        lengths.append(t)
        cover.append(len(seen & expert_cells) / len(expert_cells))
    return {"success": float(np.mean(succ)), "length": float(np.mean(lengths)), "coverage": float(np.mean(cover)),
            "still": still / sum(lengths)}


def right_moves(loaded, env) -> float:
    """Mean probability of the moves E and N at the expert cells (i, i), i < n - 1."""
    import torch

    obs = np.stack([env.obs_of(np.array([i, i])) for i in range(env.size - 1)])
    with torch.no_grad():
        p = loaded.policy.probs(torch.as_tensor(loaded.normalize(obs), dtype=torch.float32)).numpy()
    return float(p[:, RIGHT_MOVES].sum(-1).mean())


def probe_run(run: Path, episodes: int, seed: int) -> dict:
    from ailo.policy_io import load_policy
    from ailo.tasks import make_env

    try:
        train = json.loads((run / "config.json").read_text())["train"]
    except (OSError, ValueError, KeyError) as e:
        raise ValueError(f"{run}/config.json is missing or not a run's settings ({e}): pass run folders "
                         f"written by `ailo train` or bench/benchmark.py") from None
    if train.get("task") != "grid":
        raise ValueError(f"{run} is a run of task {train.get('task')!r}, not grid: pass grid-world runs")
    env = make_env("grid", train.get("mismatch", "none"))
    learner = load_policy(run / "policy")
    row = {"run": str(run), "arm": run.parent.name, "algo": train["algo"], "seed": train["seed"],
           **rollouts(learner, env, episodes, np.random.default_rng(seed)),
           "greedy": rollouts(learner, env, 1, None)["success"],
           "learner_right": right_moves(learner, env), "advisor_right": float("nan")}
    if (run / "advisor").is_dir():
        row["advisor_right"] = right_moves(load_policy(run / "advisor"), env)
    return row


def table(rows: list[dict]) -> str:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["arm"], r["algo"]), []).append(r)
    lines = ["| arm | algo | seeds | success | greedy | length | coverage | still | learner right moves "
             "| advisor right moves |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (arm, algo), rs in groups.items():
        rs = sorted(rs, key=lambda r: r["seed"])
        lines.append(f"| {arm} | {algo} | {', '.join(str(r['seed']) for r in rs)} | "
                     + " | ".join(cell([r[k] for r in rs]) for k in
                                  ("success", "greedy", "length", "coverage", "still", "learner_right",
                                   "advisor_right"))
                     + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=12345, help="seed of the sampled actions")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    try:
        rows = [probe_run(r, args.episodes, args.seed) for r in args.runs if (r / "metrics.json").exists()]
    except ValueError as e:
        ap.error(str(e))
    if not rows:
        ap.error("none of the folders is a finished run (no metrics.json): pass run folders")
    md = (f"`python bench/grid_probe.py {' '.join(str(r) for r in args.runs)}` "
          f"({args.episodes} episodes per run, action seed {args.seed})\n\n" + table(rows) + "\n")
    print(md)
    if args.out is not None:
        write_probe(args.out, "grid_probe", md, rows)


if __name__ == "__main__":
    main()
