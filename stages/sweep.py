"""Stage ``sweep``: a grid of training runs (task x mismatch x algorithm x seed) on a Ray cluster.

The grid file (YAML)::

    runs: data/runs              # run folders: {runs}/{task}/{algo}-{mismatch}-s{seed} (as `dvc repro`)
    steps: 1000000
    eval_every: 20
    tasks:                       # each task's demonstrations and RED
      hopper: {demos: data/demos.h5, red: data/red}
    mismatches: [heavy, drag, light]
    algos: [ailo, gaifo]
    seeds: [0, 1, 2]
    ppo: {}                      # optional: MaxEnt PPO overrides for every run
    params: {}                   # optional: algorithm overrides (KEY or ALGO.KEY)
    cpus_per_run: 1

Every run is ``ailo train`` with ``--resume``: a finished run (its ``metrics.json`` exists) is
skipped, a killed one continues from its checkpoint, and two sweeps over one shared folder never
train the same run at once (a lock beside each run folder). Every run's settings are checked before
anything is submitted. Without an address Ray starts a local cluster of this machine's cores; with
one (``auto``, or ``HOST:6379``) the runs go to that cluster (docs/cluster.md). ``ailo report
RUNS`` gathers the results.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

from ailo.errors import AiloError

GRID_KEYS = {"runs", "steps", "eval_every", "tasks", "mismatches", "algos", "seeds", "ppo", "params", "cpus_per_run"}


def read_grid(path: str | Path) -> dict:
    import yaml

    path = Path(path)
    if not path.is_file():
        raise AiloError(f"grid file {path} does not exist: write one (docs/cluster.md has an example)")
    try:
        grid = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise AiloError(f"{path} is not valid YAML ({str(e).splitlines()[0][:60]}): fix the grid file") from None
    if not isinstance(grid, dict):
        raise AiloError(f"{path} must be a mapping of grid keys: {', '.join(sorted(GRID_KEYS))}")
    unknown = set(grid) - GRID_KEYS
    if unknown:
        raise AiloError(f"{path}: unknown grid key {sorted(unknown)[0]!r}: use {', '.join(sorted(GRID_KEYS))}")
    for key in ("tasks", "mismatches", "algos", "seeds"):
        if not grid.get(key):
            raise AiloError(f"{path}: {key!r} is missing or empty: list at least one")
    if not isinstance(grid["tasks"], dict):
        raise AiloError(f"{path}: 'tasks' maps each task to its files, e.g. hopper: {{demos: d.h5, red: r}}")
    return grid


def jobs_of(grid: dict, base: Path) -> list[dict]:
    """One job per (task, mismatch, algorithm, seed), its settings checked (nothing is written)."""
    from ailo.algorithms import get_algorithm
    from ailo.stages.common import ppo_config
    from ailo.stages.train import scoped_params
    from ailo.trainer import TrainConfig

    runs = (base / str(grid.get("runs", "data/runs"))).resolve()
    jobs = []
    for task, files in grid["tasks"].items():
        files = files or {}
        for mm in grid["mismatches"]:
            for algo in grid["algos"]:
                cls = get_algorithm(str(algo))
                for seed in grid["seeds"]:
                    cfg = TrainConfig(task=str(task), mismatch=str(mm), algo=str(algo), seed=int(seed),
                                      steps=int(grid.get("steps", 1_000_000)),
                                      eval_every=int(grid.get("eval_every", 20)), ppo=ppo_config(grid.get("ppo") or {}),
                                      algo_params=scoped_params(str(algo), grid.get("params") or {}))
                    from ailo.config import build

                    build(cls.Params, cfg.algo_params, what=f"--algo {algo}", given=True)
                    need = {k: files.get(k) for k in cls.requires}
                    missing = [k for k, v in need.items() if not v]
                    if missing:
                        raise AiloError(f"grid: algorithm {algo!r} needs {missing[0]!r} for task {task!r}: add it "
                                        f"under tasks: {task}:")
                    jobs.append({"task": str(task), "mismatch": str(mm), "algo": str(algo), "seed": int(seed),
                                 "steps": cfg.steps, "eval_every": cfg.eval_every, "ppo": dict(grid.get("ppo") or {}),
                                 "params": dict(grid.get("params") or {}),
                                 "demos": str((base / files["demos"]).resolve()) if files.get("demos") else None,
                                 "red": str((base / files["red"]).resolve()) if files.get("red") else None,
                                 "out": str(runs / str(task) / f"{algo}-{mm}-s{seed}")})
    return jobs


def run_job(job: dict) -> dict:
    """Train one job (resuming it), unless it is finished or another process is training it."""
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("MUJOCO_GL", "egl")
    out = Path(job["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    lock = open(out.parent / f".{out.name}.lock", "w")
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return {"out": str(out), "status": "busy: another process is training it"}
        if (out / "metrics.json").is_file():
            return {"out": str(out), "status": "done before", **json.loads((out / "metrics.json").read_text())}
        from ailo.stages.train import train

        resumed = (out / "checkpoint" / "trainer.json").is_file()
        t = time.time()
        m = train(job["algo"], job["task"], job["mismatch"], out, demos=job["demos"], red=job["red"], ppo=job["ppo"],
                  params=job["params"], resume=True, show_progress=False, steps=job["steps"], seed=job["seed"],
                  eval_every=job["eval_every"])
        return {"out": str(out), "status": "resumed" if resumed else "trained", "wall_s": time.time() - t, **m}
    finally:
        lock.close()


def sweep(grid_file: str | Path, address: str | None = None, cpus_per_run: int | None = None,
          echo=print) -> list[dict]:
    grid = read_grid(grid_file)
    base = Path(grid_file).resolve().parent
    jobs = jobs_of(grid, base)
    cpus = int(cpus_per_run or grid.get("cpus_per_run", 1))
    if cpus < 1:
        raise AiloError(f"cpus_per_run is {cpus}: it must be at least 1")
    try:
        import ray
    except ImportError:
        raise AiloError("ailo sweep runs on Ray: pip install 'ailo[cluster]'") from None
    try:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as e:
        raise AiloError(f"cannot join the Ray cluster at {address!r} ({str(e).splitlines()[0][:80]}): start it with "
                        f"`ray start --head` or pass its address") from None
    try:
        remote = ray.remote(num_cpus=cpus, max_retries=0)(run_job)
        pending = {remote.remote(j): j for j in jobs}
        echo(f"{len(jobs)} runs on {ray.cluster_resources().get('CPU', 0):g} CPUs ({cpus} per run)")
        results = []
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            job = pending.pop(done[0])
            try:
                r = ray.get(done[0])
            except ray.exceptions.RayTaskError as e:
                cause = getattr(e, "cause", None)
                msg = str(cause) if isinstance(cause, AiloError) else str(e).splitlines()[-1]
                r = {"out": job["out"], "status": f"failed: {msg}"}
            results.append(r)
            score = r.get("final_eval_normalized")
            echo(f"{job['task']} {job['algo']} {job['mismatch']} seed {job['seed']}: {r['status']}"
                 + (f", eval normalized {score:.3f}" if isinstance(score, float) else ""))
        return results
    finally:
        ray.shutdown()
