"""Score policies' trajectories with one AILO run's reward nets: where does its learned reward point?

Loads a finished (or checkpointed) ``ailo train --algo ailo`` run, rolls out each policy in the
run's l-MDP, and scores every step with the run's own ``f_omega`` (the learner's reward, in the
run's ``reward-form``), ``D'`` (the state log-ratio ``log rho_e/rho_pi``) and RED. Reference
policies (``--policy NAME=FOLDER``, e.g. the RL oracle of the same mismatch, or the expert) show
whether the reward prefers them to what the learner ended up doing: if it does, the learner is
stuck in a local optimum of a reward that still points the right way; if not, the reward itself
is what went wrong.

    python bench/reward_probe.py runs/bench/ailo-heavy-s1 \\
        --policy rl-oracle=runs/bench/rl-heavy-s0/policy --policy expert=runs/expert_hopper/best_policy \\
        --out results/hopper_ailo_probe/reward_probe.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

SEGMENTS = ((0, 100), (100, 300), (300, 1000))


def rollout(make, policy, normalize, episodes: int, seed: int, max_steps: int, rng=None) -> list[dict]:
    """``episodes`` episodes of ``policy`` (its mean action, or sampled from ``rng``) in fresh envs
    from ``make()``, reset with seeds ``seed + k``, on the library's episode runner."""
    from ailo.vec_env import run_episodes

    envs = [make() for _ in range(episodes)]
    try:
        ep = run_episodes(envs, policy, normalize, [seed + k for k in range(episodes)], max_steps, record=True, rng=rng)
    finally:
        for env in envs:
            env.close()
    return [{**t, "return": float(r)} for t, r in zip(ep.transitions, ep.returns)]


def score(trainer, episodes: list[dict], gamma: float) -> dict:
    """Per-step means of the run's reward, RED score and D' log-ratio over ``episodes``."""
    from ailo.rewards import reward_from_logits

    algo = trainer.algo
    per = []
    for e in episodes:
        f = reward_from_logits(torch.as_tensor(algo.f.logits(e["obs"], e["act"])),
                               algo.p.reward_form).numpy()
        per.append({"f": f, "red": algo.red.score(e["obs"], e["next_obs"]), "dlog": algo.d_state.logits(e["obs"])})
    cat = {k: np.concatenate([p[k] for p in per]) for k in ("f", "red", "dlog")}
    res = {"episodes": len(episodes), "length": float(np.mean([len(p["f"]) for p in per])),
           "return": float(np.mean([e["return"] for e in episodes])),
           "reward_per_step": float(cat["f"].mean()),
           "discounted_reward": float(np.mean([(p["f"] * gamma ** np.arange(len(p["f"]))).sum() for p in per])),
           "undiscounted_reward": float(np.mean([p["f"].sum() for p in per])),
           "red_per_step": float(cat["red"].mean()), "state_log_ratio": float(cat["dlog"].mean())}
    for lo, hi in SEGMENTS:
        seg = [p["f"][lo:hi] for p in per if len(p["f"]) > lo]
        res[f"reward_steps_{lo}_{hi}"] = float(np.concatenate(seg).mean()) if seg else None
    if trainer.expert_mean:
        res["normalized"] = res["return"] / trainer.expert_mean
    return res


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="an `ailo train --algo ailo` output folder (config.json, checkpoint/)")
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=FOLDER",
                    help="a saved policy to score as well (repeatable)")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--out", type=Path, default=None, help="write the table as JSON here")
    args = ap.parse_args(argv)

    torch.set_num_threads(1)
    from ailo.checkpoint import write_json
    from ailo.errors import AiloError
    from ailo.policy_io import load_policy
    from ailo.stages.common import load_run
    from ailo.tasks import make_env

    try:
        trainer = load_run(args.run)
        cfg = trainer.cfg
        if cfg.algo != "ailo":
            trainer.close()
            raise AiloError(f"{args.run} is a {cfg.algo!r} run: the probe reads AILO's f_omega, D' and RED")
        refs = {}
        for item in args.policy:
            name, sep, folder = item.partition("=")
            if not sep:
                raise AiloError(f"--policy {item!r}: write NAME=FOLDER")
            refs[name] = load_policy(folder)
    except (AiloError, OSError, KeyError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None

    rng = np.random.default_rng(args.seed)
    ppo, algo = trainer.ppo, trainer.algo

    policies = {"learner (mean action)": (ppo.policy, ppo.normalize, None),
                "learner (sampled)": (ppo.policy, ppo.normalize, rng),
                "advisor (mean action)": (algo.advisor, algo.norm.normalize, None)}
    policies.update({name: (lp.policy, lp.normalize, None) for name, lp in refs.items()})
    rows = {}
    for name, (policy, normalize, sampler) in policies.items():
        eps = rollout(lambda: make_env(trainer.spec, trainer.mismatch), policy, normalize, args.episodes, args.seed,
                      trainer.vec.max_steps, rng=sampler)
        rows[name] = score(trainer, eps, cfg.ppo.gamma)
    trainer.close()
    head = f"{'policy':24s} {'length':>6s} {'norm.':>5s} {'r/step':>6s} {'r 0-100':>7s} {'r 100-300':>9s} " \
           f"{'r 300+':>6s} {'disc. r':>7s} {'RED':>5s} {'log D ratio':>11s}"
    print(f"{args.run} at {trainer.env_steps} env steps; r = the run's reward ({algo.p.reward_form}), "
          f"discounted with gamma {cfg.ppo.gamma}")
    print(head)
    for name, r in rows.items():
        seg = [r[f"reward_steps_{lo}_{hi}"] for lo, hi in SEGMENTS]
        seg = ["-" if v is None else f"{v:.3f}" for v in seg]
        print(f"{name:24s} {r['length']:6.0f} {r.get('normalized', float('nan')):5.2f} {r['reward_per_step']:6.3f} "
              f"{seg[0]:>7s} {seg[1]:>9s} {seg[2]:>6s} {r['discounted_reward']:7.2f} {r['red_per_step']:5.3f} "
              f"{r['state_log_ratio']:11.2f}")
    result = {"run": str(args.run), "env_steps": trainer.env_steps, "gamma": cfg.ppo.gamma,
              "reward_form": algo.p.reward_form, "episodes": args.episodes, "seed": args.seed,
              "policies": {n: f for n, _, f in (i.partition("=") for i in args.policy)},
              "rows": rows}
    if args.out is not None:
        write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
