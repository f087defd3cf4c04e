"""Eq. 4 at the expert states of finished AILO runs: how much r_RED one l-MDP step after an action
says about the action, and how close each policy comes to its best.

Eq. 4 asks the advisor for ``max E_{s_e} r_RED(s_e, s')`` with ``s'`` one step of the learner's
dynamics after its action at the expert state ``s_e``. For each run folder (with its
``checkpoint/``), the l-MDP is put into each demonstration state (``ailo.tasks.set_state_from_obs``)
and stepped once with:

- ``learner`` and ``advisor``: each policy's mean action;
- ``zero``: no torque; ``uniform``: uniformly random actions (mean of 5 draws);
- ``best``: a per-state cross-entropy search over actions for the highest one-step r_RED (8 rounds of
  32 candidates, the 6 best kept), an estimate of Eq. 4's maximum;
- ``expert`` (with ``--expert``): the demonstrator's mean action, applied in the l-MDP.

With ``--expert``, the mean distance of each action to the expert's is listed too. Usage:

    python bench/eq4_probe.py runs/x/ailo-heavy-s3 ... [--expert runs/expert/best_policy]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

COLUMNS = ("learner", "advisor", "zero", "uniform", "best")
DISTANCES = ("learner", "advisor", "zero", "best")


def cem(score, n_states: int, low: np.ndarray, high: np.ndarray, rng: np.random.Generator, rounds: int = 8,
        candidates: int = 32, elite: int = 6) -> np.ndarray:
    """Per-state cross-entropy search for the actions that maximize ``score(actions)`` (one value per
    state), inside ``[low, high]``."""
    mu = np.broadcast_to((low + high) / 2, (n_states, len(low))).copy()
    sd = np.broadcast_to((high - low) / 3, (n_states, len(low))).copy()
    for _ in range(rounds):
        cand = np.clip(mu[:, None] + sd[:, None] * rng.standard_normal((n_states, candidates, len(low))), low, high)
        sc = np.stack([score(cand[:, j]) for j in range(candidates)], 1)
        best = np.take_along_axis(cand, np.argsort(-sc, 1)[:, :elite, None], 1)
        mu, sd = best.mean(1), best.std(1) + 0.01 * (high - low)
    return mu


def probe(trainer, expert=None, seed: int = 0) -> tuple[dict, dict]:
    """``({column: mean one-step r_RED}, {column: mean distance to the expert's action})`` for a
    trainer of AILO; the second is empty without ``expert`` (a :class:`ailo.policy_io.LoadedPolicy`)."""
    algo = trainer.algo
    s = np.asarray(algo.ctx.demos.observations, np.float64)
    low, high = trainer.vec.action_space.low, trainer.vec.action_space.high
    rng = np.random.default_rng(seed)

    def score(actions: np.ndarray) -> np.ndarray:
        return algo.red.score(s, algo.step_from(s, actions))

    actions = {"learner": np.asarray(algo.ctx.ppo.mean_action(s), np.float64),
               "advisor": np.asarray(algo.advisor.mean_applied_np(algo.norm.normalize(s)), np.float64),
               "zero": np.zeros((len(s), len(low)))}
    if expert is not None:
        actions["expert"] = np.asarray(expert.policy.mean_applied_np(expert.normalize(s)), np.float64)
    out = {k: float(score(a).mean()) for k, a in actions.items()}
    out["uniform"] = float(np.mean([score(rng.uniform(low, high, (len(s), len(low)))).mean() for _ in range(5)]))
    actions["best"] = cem(score, len(s), low, high, rng)
    out["best"] = float(score(actions["best"]).mean())
    dist = {}
    if expert is not None:
        dist = {k: float(np.linalg.norm(a - actions["expert"], axis=1).mean()) for k, a in actions.items()
                if k != "expert"}
    return out, dist


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="AILO run folders with their checkpoint/")
    ap.add_argument("--expert", type=Path, default=None, help="the demonstrator's policy folder")
    args = ap.parse_args(argv)
    import torch

    import advice_probe
    from ailo.errors import AiloError
    from ailo.policy_io import load_policy

    torch.set_num_threads(1)
    try:
        expert = load_policy(args.expert) if args.expert is not None else None
    except AiloError as e:
        ap.error(str(e))
    cols = COLUMNS + (("expert",) if expert is not None else ())
    lines = ["One-step r_RED at the expert states (Eq. 4), by action:", "",
             "| run | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    dist_lines = ["", "Mean distance to the expert's action:", "",
                  "| run | " + " | ".join(DISTANCES) + " |", "|---|" + "---|" * len(DISTANCES)]
    for run in args.runs:
        trainer = advice_probe.load_or_exit(ap, run)
        try:
            if expert is not None:
                expert.check_obs_dim(trainer.algo.obs_dim, str(args.expert), trainer.cfg.task)
            score, dist = probe(trainer, expert)
        except AiloError as e:
            ap.error(str(e))
        finally:
            trainer.close()
        name = f"{run.parent.name}/{run.name}"
        lines.append(f"| {name} | " + " | ".join(f"{score[c]:.3f}" for c in cols) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
        if dist:
            dist_lines.append(f"| {name} | " + " | ".join(f"{dist[c]:.2f}" for c in DISTANCES) + " |")
    print("\n".join(lines + (dist_lines if expert is not None else [])))


if __name__ == "__main__":
    main()
