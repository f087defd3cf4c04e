"""Env steps per second of ``ailo`` training vs Stable-Baselines3 PPO, same machine, same run.

Two settings: the paper-like one (1 env x 2048 steps, minibatch 64, 5 epochs; SB3 is
update-bound there) and an env-bound one (8 envs x 256 steps, minibatch 512, 5 epochs). For each:
SB3 PPO (MlpPolicy, separate 64-64 tanh policy and value nets, orthogonal init, lr 1e-4), our
``rl`` (MaxEnt PPO on the env reward) and our ``ailo`` (all five networks updated every
iteration: learner, critic, advisor, f_omega, D'; RED inference), each from scratch for the same
number of env steps on Hopper-v5, torch at 1 thread. Evaluation is off in every row.

    python bench/throughput.py --steps 40960 --out results/throughput
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import torch  # noqa: E402

torch.set_num_threads(1)

SETTINGS = {
    "paper-like": dict(n_envs=1, n_steps=2048, minibatch=64, epochs=5),
    "env-bound": dict(n_envs=8, n_steps=256, minibatch=512, epochs=5),
}
#: ours may step envs in worker processes (``PPOConfig.env_workers``; results do not change)
ENV_WORKERS = {"paper-like": 1, "env-bound": 2}


def sb3_steps_per_s(setting: dict, steps: int, seed: int) -> float:
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env("Hopper-v5", n_envs=setting["n_envs"], seed=seed)
    model = PPO("MlpPolicy", env, n_steps=setting["n_steps"], batch_size=setting["minibatch"],
                n_epochs=setting["epochs"], learning_rate=1e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, seed=seed, device="cpu", verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh))
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    el = time.perf_counter() - t
    done = model.num_timesteps
    env.close()
    del gym
    return done / el


def ailo_steps_per_s(setting: dict, steps: int, seed: int, algo: str, demos=None, red=None, env_workers: int = 1) -> float:
    from conftest import tiny_config  # the tests' one fast configuration, at this setting's sizes

    cfg = tiny_config(algo, mismatch="heavy" if algo != "rl" else "none", seed=seed,
                      iterations=max(2, steps // (setting["n_envs"] * setting["n_steps"])),
                      n_envs=setting["n_envs"], n_steps=setting["n_steps"],
                      ppo={"minibatch": setting["minibatch"], "epochs": setting["epochs"], "lr": 1e-4,
                           "env_workers": env_workers})
    from ailo.trainer import Trainer

    tr = Trainer(cfg, demos=demos, red=red)
    # the final iteration evaluates; measure the loop without it
    t = time.perf_counter()
    for _ in range(cfg.iterations - 1):
        tr.step()
    el = time.perf_counter() - t
    n = tr.env_steps
    tr.close()
    return n / el


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=40960, help="env steps per measurement")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results/throughput"))
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    args = ap.parse_args()
    from conftest import synthetic_hopper  # the tests' synthetic demonstrations and RED

    demos, red = synthetic_hopper(seed=args.seed)
    rows = []
    for name in args.settings:
        s = SETTINGS[name]
        sb3 = sb3_steps_per_s(s, args.steps, args.seed)
        w = ENV_WORKERS[name]
        ours = ailo_steps_per_s(s, args.steps, args.seed, "rl", env_workers=w)
        ailo = ailo_steps_per_s(s, args.steps, args.seed, "ailo", demos, red, env_workers=w)
        row = {"setting": name, **s, "env_workers": w, "steps": args.steps, "sb3_ppo_steps_per_s": sb3,
               "ailo_rl_steps_per_s": ours, "ailo_ailo_steps_per_s": ailo, "ratio_rl_vs_sb3": ours / sb3,
               "ratio_ailo_vs_sb3": ailo / sb3}
        if w > 1:
            row["ailo_rl_1proc_steps_per_s"] = ailo_steps_per_s(s, args.steps, args.seed, "rl", env_workers=1)
            row["ratio_rl_1proc_vs_sb3"] = row["ailo_rl_1proc_steps_per_s"] / sb3
            row["ratio_rl_workers_vs_1proc"] = ours / row["ailo_rl_1proc_steps_per_s"]
        print(json.dumps(row), flush=True)
        rows.append(row)
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"command": " ".join(["python", "bench/throughput.py", *sys.argv[1:]]), "machine": platform.processor() or
            platform.machine(), "cpus": os.cpu_count(), "torch": torch.__version__, "python": platform.python_version()}
    (args.out / "throughput.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    lines = ["| setting | envs x steps | minibatch | env processes (ours) | SB3 PPO steps/s | ailo rl steps/s | ratio |"
             " ailo ailo steps/s | ratio |",
             "|---|---|---|---|---|---|---|---|---|"]
    extra = []
    for r in rows:
        lines.append(f"| {r['setting']} | {r['n_envs']} x {r['n_steps']} | {r['minibatch']} | {r['env_workers']} | "
                     f"{r['sb3_ppo_steps_per_s']:.0f} | {r['ailo_rl_steps_per_s']:.0f} | {r['ratio_rl_vs_sb3']:.2f}x | "
                     f"{r['ailo_ailo_steps_per_s']:.0f} | {r['ratio_ailo_vs_sb3']:.2f}x |")
        if "ailo_rl_1proc_steps_per_s" in r:
            lines.append(f"| {r['setting']} (ours in one process) | | | 1 | | {r['ailo_rl_1proc_steps_per_s']:.0f} | "
                         f"{r['ratio_rl_1proc_vs_sb3']:.2f}x | | |")
            extra.append(f"- {r['setting']}: `rl` with {r['env_workers']} env processes runs "
                         f"{r['ratio_rl_workers_vs_1proc']:.2f}x as fast as in one process.")
    if extra:
        lines += ["", *extra]
    (args.out / "throughput.md").write_text(f"Command: `{meta['command']}`\n\n" + "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
