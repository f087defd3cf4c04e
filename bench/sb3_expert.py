"""An expert this project did not train: Stable-Baselines3 PPO, written as ailo demonstrations.

Methods are checked with demonstrations from independent experts, not only from
``ailo train-expert``'s. This trains SB3's PPO (``--preset default``: SB3's own defaults; ``zoo``: the RL
Zoo's tuned values), with observation and reward normalization, evaluates it over 10 episodes
with its deterministic action in the unmodified env (raw returns), then records 10 rollouts and
writes ``--transitions`` pairs ``(s, s')`` of raw observations in ailo's HDF5 schema (see
docs/data-format.md), so ``ailo pretrain-red`` and ``ailo train`` read it like any other file.

SB3 is a benchmark dependency only (``pip install -e .[bench]``); nothing in ``ailo`` imports it.

    python bench/sb3_expert.py --task hopper --steps 1000000 --seed 0 \\
        --model runs/sb3_hopper_s0 --out runs/demos_hopper_sb3.h5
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

_ZOO_BIG = dict(log_std_init=-2, ortho_init=False, net_arch=dict(pi=[256, 256], vf=[256, 256]))
#: Hyperparameters per preset and Gymnasium id: ``default`` is SB3's own PPO defaults (64-64 tanh
#: nets, 2048 steps, minibatch 64, 10 epochs, lr 3e-4), the usual MuJoCo benchmark setting; ``zoo``
#: the RL Zoo's tuned values (rl-baselines3-zoo, hyperparams/ppo.yml). Both with VecNormalize.
PRESETS = {
    "default": {env: dict(kwargs={}, policy={}) for env in ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5")},
    "zoo": {
        "Hopper-v5": dict(kwargs=dict(n_steps=512, batch_size=32, gamma=0.999, learning_rate=9.80828e-05,
                                      ent_coef=0.00229519, clip_range=0.2, n_epochs=5, gae_lambda=0.99,
                                      max_grad_norm=0.7, vf_coef=0.835671), policy=dict(_ZOO_BIG, relu=True)),
        "Walker2d-v5": dict(kwargs=dict(n_steps=512, batch_size=32, gamma=0.99, learning_rate=5.05041e-05,
                                        ent_coef=0.000585045, clip_range=0.1, n_epochs=20, gae_lambda=0.95,
                                        max_grad_norm=1.0, vf_coef=0.871923), policy={}),
        "HalfCheetah-v5": dict(kwargs=dict(n_steps=512, batch_size=64, gamma=0.98, learning_rate=2.0633e-05,
                                           ent_coef=0.000401762, clip_range=0.1, n_epochs=20, gae_lambda=0.92,
                                           max_grad_norm=0.8, vf_coef=0.58096), policy=dict(_ZOO_BIG, relu=True)),
    },
}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="hopper")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", type=Path, required=True, help="folder for the SB3 model and its normalizer")
    ap.add_argument("--out", type=Path, required=True, help="demonstrations (.h5) to write")
    ap.add_argument("--transitions", type=int, default=None, help="default: the task's (50; 1000 for humanoid)")
    ap.add_argument("--rollouts", type=int, default=10)
    ap.add_argument("--preset", choices=list(PRESETS), default="default")
    args = ap.parse_args(argv)

    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from ailo.demos import write_demos
    from ailo.tasks import get_task

    torch.set_num_threads(1)
    spec = get_task(args.task)
    if spec.env_id not in PRESETS[args.preset]:
        ap.error(f"no {args.preset} hyperparameters here for {spec.env_id}: use one of {', '.join(PRESETS[args.preset])}")
    hp = PRESETS[args.preset][spec.env_id]
    policy_kwargs = dict(hp["policy"])
    if policy_kwargs.pop("relu", False):
        policy_kwargs["activation_fn"] = torch.nn.ReLU
    gamma = hp["kwargs"].get("gamma", 0.99)
    args.model.mkdir(parents=True, exist_ok=True)
    model_file, norm_file = args.model / "model.zip", args.model / "vecnormalize.pkl"
    if not model_file.exists():
        env = VecNormalize(DummyVecEnv([lambda: gym.make(spec.env_id)]), gamma=gamma)
        env.seed(args.seed)
        model = PPO("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0, **hp["kwargs"],
                    policy_kwargs=policy_kwargs)
        model.learn(total_timesteps=args.steps, progress_bar=False)
        model.save(model_file)
        env.save(str(norm_file))
    # the files above are SB3's own (its format is a pickle); they stay in the user's runs folder
    model = PPO.load(model_file, device="cpu")
    stats = VecNormalize.load(str(norm_file), DummyVecEnv([lambda: gym.make(spec.env_id)]))

    env = gym.make(spec.env_id)
    rets, obs_pool, nxt_pool = [], [], []
    for k in range(args.rollouts):
        o, _ = env.reset(seed=2 * (args.seed * 100_000 + k) + 1)
        done, ret = False, 0.0
        while not done:
            a, _ = model.predict(stats.normalize_obs(o[None]), deterministic=True)
            o2, r, term, trunc, _ = env.step(a[0])
            obs_pool.append(o)
            nxt_pool.append(o2)
            ret += float(r)
            done = term or trunc
            o = o2
        rets.append(ret)
    n = args.transitions or spec.demo_transitions
    idx = np.sort(np.random.default_rng(args.seed).choice(len(obs_pool), n, replace=False))
    write_demos(args.out, np.array(obs_pool)[idx], np.array(nxt_pool)[idx], task=spec.name, mismatch="none",
                expert_return_mean=float(np.mean(rets)), expert_return_std=float(np.std(rets)),
                n_rollouts=args.rollouts, seed=args.seed,
                extra={"expert_path": f"stable-baselines3 PPO ({model_file})", "pool_transitions": len(obs_pool)})
    summary = {"task": spec.name, "env_id": spec.env_id, "steps": args.steps, "seed": args.seed,
               "returns": rets, "return_mean": float(np.mean(rets)), "return_std": float(np.std(rets)),
               "demos": str(args.out), "transitions": n, "pool_transitions": len(obs_pool),
               "preset": args.preset, "hyperparameters": hp["kwargs"]}
    (args.model / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
