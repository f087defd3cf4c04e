"""The imitation benchmark: algorithms x mismatches x seeds on one task, then one report.

Every run is ``stages.train.train`` with the same MaxEnt PPO settings, the same expert
demonstrations and (for AILO) the same pretrained RED, so runs differ only in the algorithm.
Runs go to a process pool (``--workers``, one core each) or, with ``--backend ray``, to Ray tasks
(a local cluster, or ``--address`` for a real one). A run whose ``metrics.json`` exists is skipped,
so a killed benchmark continues where it stopped (and a run killed mid-way resumes from its
checkpoint).

    python bench/benchmark.py --algos ailo --mismatches heavy drag light --steps 1000000 \\
        --demos runs/demos_hopper.h5 --red runs/red_hopper --runs runs/bench --report results/hopper
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: Every benchmark run uses the library's defaults (ailo.ppo.PPOConfig and each algorithm's
#: Params): the one recipe of the README, params.yaml and `ailo train`. Overrides (--ppo, --param)
#: are for ablations and are written into the report's COMMAND.md.
PPO: dict = {}
PARAMS: dict = {}


def _typed(cls: type, overrides: dict) -> dict:
    """``overrides`` (strings from the command line, or values) coerced to the types of ``cls``'s
    fields and checked, by the parser the stages use (:func:`ailo.config.build`); raises
    :class:`ailo.errors.AiloError` on an unknown key, a malformed or an out-of-bounds value, or a
    setting named where its mode does not read it."""
    from ailo.config import build

    built = build(cls, overrides, given=True)
    return {key: getattr(built, key.replace("-", "_")) for key in overrides}


def run_folder(runs: Path, algo: str, mismatch: str, seed: int) -> Path:
    """Where a benchmark run of ``runs`` lives (``{algo}-{mismatch}-s{seed}``)."""
    return Path(runs) / f"{algo}-{mismatch}-s{seed}"


def run_one(job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    out = Path(job["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    # several benchmark processes may share a runs folder: a run is done by whoever locks it first
    # (the lock goes with the process, so a killed run is free to resume)
    lock = open(out.parent / f".{out.name}.lock", "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        return {"skipped": "running in another benchmark process"}
    try:
        if (out / "metrics.json").exists():
            return json.loads((out / "metrics.json").read_text())
        return _train(job, out)
    finally:
        lock.close()


def _train(job: dict, out: Path) -> dict:
    from ailo.stages.train import train

    t = time.time()
    m = train(job["algo"], job["task"], job["mismatch"], out, demos=job["demos"], red=job["red"], steps=job["steps"],
              seed=job["seed"], ppo=job["ppo"], params=job["params"], eval_every=job["eval_every"],
              resume=True, show_progress=False)
    m["bench_wall_s"] = time.time() - t
    return m


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="hopper")
    ap.add_argument("--algos", nargs="+", default=["ailo", "gaifo", "vail", "bco", "i2l", "rl"])
    ap.add_argument("--mismatches", nargs="+", default=["heavy", "drag", "light"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--baseline-steps", type=int, default=None, help="steps of every algorithm but ailo (default: --steps)")
    ap.add_argument("--eval-every", type=int, default=20)
    ap.add_argument("--demos", required=True)
    ap.add_argument("--red", required=True)
    ap.add_argument("--runs", type=Path, default=Path("runs/bench"))
    ap.add_argument("--report", type=Path, default=None, help="write the report (table, curves) here")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--backend", choices=["process", "ray"], default="process")
    ap.add_argument("--address", default=None, help="Ray cluster address (default: a local cluster)")
    ap.add_argument("--ppo", action="append", default=[], metavar="[ALGO.]KEY=VALUE",
                    help="override one PPO setting of every run, or of one algorithm's runs with an ALGO. prefix "
                         "(repeatable), e.g. --ppo lr=1e-4 --ppo rl.normalize-reward=false")
    ap.add_argument("--param", action="append", default=[], metavar="ALGO.KEY=VALUE",
                    help="override one algorithm setting (repeatable), e.g. --param ailo.advisor-lr=3e-4")
    return ap


def make_jobs(args: argparse.Namespace, ap: argparse.ArgumentParser) -> list[dict]:
    """One job per (mismatch, algorithm, seed), with its PPO and algorithm settings resolved."""
    ppo = {a: dict(PPO) for a in args.algos}
    params = {a: dict(PARAMS.get(a, {})) for a in args.algos}
    for item in args.ppo:
        key, sep, val = item.partition("=")
        algo, dot, name = key.rpartition(".")
        if not sep or (dot and algo not in ppo):
            ap.error(f"--ppo {item!r}: expected [ALGO.]KEY=VALUE with ALGO one of {', '.join(args.algos)}")
        for a in ([algo] if dot else args.algos):
            ppo[a][name.replace("-", "_")] = val
    for item in args.param:
        scoped, sep, val = item.partition("=")
        algo, dot, key = scoped.partition(".")
        if not (sep and dot) or algo not in params:
            ap.error(f"--param {item!r}: expected ALGO.KEY=VALUE with ALGO one of {', '.join(args.algos)}")
        params[algo][key] = val
    from ailo.algorithms import get_algorithm
    from ailo.errors import AiloError
    from ailo.ppo import PPOConfig

    try:
        ppo = {a: _typed(PPOConfig, v) for a, v in ppo.items()}
        params = {a: _typed(get_algorithm(a).Params, v) for a, v in params.items()}
    except AiloError as e:
        ap.error(str(e))

    def steps(algo: str) -> int:
        return args.steps if algo == "ailo" or args.baseline_steps is None else args.baseline_steps

    jobs = [{"algo": a, "task": args.task, "mismatch": mm, "seed": s, "steps": steps(a),
             "eval_every": args.eval_every, "demos": args.demos, "red": args.red,
             "ppo": ppo[a], "params": params[a],
             "out": str(run_folder(args.runs, a, mm, s))}
            for mm in args.mismatches for a in args.algos for s in args.seeds]
    jobs.sort(key=lambda j: -j["steps"])  # longest first, so the pool ends together
    return jobs


def main(argv: list[str] | None = None) -> None:
    ap = parser()
    args = ap.parse_args(argv)
    jobs = make_jobs(args, ap)
    results = []
    if args.backend == "ray":
        import ray

        ray.init(address=args.address, num_cpus=None if args.address else args.workers, include_dashboard=False)
        remote = ray.remote(num_cpus=1)(run_one)
        results = ray.get([remote.remote(j) for j in jobs])
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = {pool.submit(run_one, j): j for j in jobs}
            for f in as_completed(futures):
                j = futures[f]
                m = f.result()
                if "skipped" in m:
                    print(f"{j['algo']:6s} {j['mismatch']:6s} seed {j['seed']}: {m['skipped']}", flush=True)
                    continue
                print(f"{j['algo']:6s} {j['mismatch']:6s} seed {j['seed']}: eval normalized "
                      f"{m.get('final_eval_normalized', float('nan')):.3f}", flush=True)
                results.append(m)
    if args.report is not None:
        from ailo.stages.report import report

        report([j["out"] for j in jobs], args.report, title=f"{args.task}: {', '.join(args.algos)}")
        cmd = " ".join(["python", "bench/benchmark.py", *(sys.argv[1:] if argv is None else argv)])
        from ailo.checkpoint import atomic_write

        with atomic_write(args.report / "COMMAND.md") as tmp:
            tmp.write_text(f"```\n{cmd}\n```\n\nPPO per algorithm: {json.dumps({j['algo']: j['ppo'] for j in jobs})}\n\n"
                           f"Algorithm settings: {json.dumps({j['algo']: j['params'] for j in jobs})}\n")


if __name__ == "__main__":
    main()
