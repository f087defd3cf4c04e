"""Stage ``collect-expert``: run the expert in its MDP, subsample transitions, write the HDF5 demos.

The expert acts with its mean action for ``rollouts`` full episodes on evaluation seeds. Its mean
and std return over those episodes become the normalizer stored in the file. ``transitions``
pairs ``(s, s')`` are drawn uniformly without replacement from all steps of all rollouts (paper
A.2: 50 transitions, 1000 for Humanoid); a pair never spans two episodes. Where the rollouts repeat
a pair (a deterministic expert in a deterministic world: the grid), the draw is over the distinct pairs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ailo.demos import write_demos
from ailo.errors import AiloError
from ailo.evaluation import Evaluator
from ailo.gridworld import DiagonalExpert, GridWorld
from ailo.outputs import check_output_file
from ailo.policy_io import LoadedPolicy, load_policy
from ailo.tasks import get_task
from ailo.vec_env import eval_env_seed


def resolve_policy_dir(path: str | Path) -> Path:
    """Accept either a policy folder or a run folder that contains ``policy/``."""
    path = Path(path)
    if (path / "policy" / "policy.json").exists():
        return path / "policy"
    return path


def _scripted(expert: str) -> LoadedPolicy:
    task = expert.split(":", 1)[1]
    if task != "grid":
        raise AiloError(f"no scripted expert for task {task!r}: use scripted:grid or a folder from `ailo train-expert`")
    return LoadedPolicy(DiagonalExpert(GridWorld().size), None, {"task": "grid", "mismatch": "none"})


def _is_demos(path: Path) -> bool:
    try:
        import h5py

        with h5py.File(path, "r") as f:
            return "schema_version" in f.attrs and "observations" in f
    except OSError:
        return False


def collect_expert(expert: str | Path, out: str | Path, transitions: int | None = None, rollouts: int = 10,
                   seed: int = 0, force: bool = False, format: str = "hdf5") -> dict:  # noqa: A002
    """Write demonstrations of ``expert`` (a run/policy folder, or ``scripted:grid``) to ``out``:
    an ailo HDF5 file (a new file, an earlier demonstration file, or with ``force`` any file), or
    with ``format="minari"`` a Minari dataset of the whole rollouts, ``out`` its id."""
    for name, value, lo in (("--transitions", transitions, 1), ("--rollouts", rollouts, 1), ("--seed", seed, 0)):
        if value is not None and value < lo:
            raise AiloError(f"{name} is {value}: it must be at least {lo}")
    if format not in ("hdf5", "minari"):
        raise AiloError(f"--format {format!r}: use hdf5 or minari")
    if format == "hdf5":
        check_output_file(out, _is_demos, "an ailo demonstration file", force=force)
    if str(expert).startswith("scripted:"):
        loaded = _scripted(str(expert))
    else:
        loaded = load_policy(resolve_policy_dir(expert))
    task = loaded.meta.get("task")
    mismatch = loaded.meta.get("mismatch", "none")
    spec = get_task(task)
    n = transitions if transitions is not None else spec.demo_transitions
    ev = Evaluator(spec, mismatch, rollouts, seed)
    try:
        loaded.check_obs_dim(ev.vec.observation_space.shape[0], str(expert), task)
        result = ev.run(loaded.policy, loaded.normalize, record=True)
    finally:
        ev.close()
    returns, episodes = result.returns, result.episodes
    if format == "minari":
        from ailo.minari_io import write_minari

        folder = write_minari(str(out), result.transitions, task, mismatch, algorithm_name=f"ailo expert {expert}",
                              seeds=[eval_env_seed(seed, k) for k in range(rollouts)], force=force)
        return {"out": str(out), "format": "minari", "folder": folder, "task": task, "mismatch": mismatch,
                "episodes": rollouts, "steps": int(sum(len(t["act"]) for t in result.transitions)),
                "expert_return_mean": float(np.mean(returns)), "expert_return_std": float(np.std(returns))}
    obs = np.concatenate([e[0] for e in episodes])
    nxt = np.concatenate([e[1] for e in episodes])
    pool = len(obs)
    # a deterministic expert in a deterministic world (the grid) repeats its episodes: draw from the
    # distinct pairs, so a file never holds the same transition twice (a pool without repeats, every
    # MuJoCo one, is drawn from as it is)
    _, first = np.unique(np.concatenate([obs, nxt], axis=1), axis=0, return_index=True)
    if len(first) < pool:
        keep = np.sort(first)
        obs, nxt = obs[keep], nxt[keep]
    if n > len(obs):
        raise AiloError(f"asked for {n} transitions but {rollouts} rollouts gave only {len(obs)} distinct ones: "
                        f"pass more --rollouts or fewer --transitions")
    idx = np.sort(np.random.default_rng(seed).choice(len(obs), n, replace=False))
    write_demos(out, obs[idx], nxt[idx], task=task, mismatch=mismatch, expert_return_mean=float(np.mean(returns)),
                expert_return_std=float(np.std(returns)), n_rollouts=rollouts, seed=seed,
                extra={"expert_path": str(expert), "pool_transitions": int(pool),
                       **({"expert_forward_mean": float(np.mean(result.forward))} if result.forward is not None
                          else {})})
    return {"out": str(out), "task": task, "mismatch": mismatch, "transitions": n, "rollouts": rollouts,
            "pool_transitions": int(pool), "distinct_transitions": int(len(obs)),
            "expert_return_mean": float(np.mean(returns)), "expert_return_std": float(np.std(returns)),
            **({"expert_forward_mean": float(np.mean(result.forward))} if result.forward is not None else {})}
