"""Minari datasets in and out, through minari's own API (``pip install 'ailo[minari]'``).

* :func:`read_minari` turns a dataset (its id in the local Minari root, or its folder) into
  :class:`ailo.demos.Demos`: every consecutive observation pair of an episode is a candidate (never
  across episodes), ``transitions`` of them are drawn uniformly without replacement, and the
  normalizer is the mean episode return (or the ``expert_return`` given).
* :func:`write_minari` stores an expert's episodes as a dataset with
  ``minari.create_dataset_from_buffers``, its environment the registered ``ailo/<Task>`` id, so
  ``minari.load_dataset(id).recover_environment()`` rebuilds the expert's MDP.

ailo's own HDF5 files never need minari.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.registration import IDS
from ailo.tasks import TASKS, get_task, parse_mismatch


def _minari():
    try:
        import minari
    except ImportError:
        raise AiloError("reading or writing a Minari dataset needs minari: pip install 'ailo[minari]'") from None
    return minari


def _task_of(env_id: str | None, kwargs: dict) -> tuple[str | None, str]:
    """ailo's task (and the e-MDP's mismatch) of a dataset's env spec id."""
    if env_id in IDS:
        return IDS[env_id], str(kwargs.get("mismatch", "none"))
    for name, spec in TASKS.items():
        if spec.env_id and spec.env_id == env_id:
            return name, "none"
    return None, "none"


def open_dataset(source: str | Path):
    minari = _minari()
    path = Path(source)
    try:
        if path.is_dir():
            data = path / "data" if (path / "data").is_dir() else path
            return minari.MinariDataset(data)
        return minari.load_dataset(str(source))
    except (FileNotFoundError, ValueError, KeyError, OSError) as e:
        raise AiloError(f"no Minari dataset {source!r} ({str(e).splitlines()[0][:80]}): pass an ailo .h5 file, a "
                        f"dataset id of `minari list local`, or a dataset folder") from None


def read_minari(source: str | Path, task: str | None = None, transitions: int | None = None,
                expert_return: float | None = None, seed: int = 0) -> Demos:
    ds = open_dataset(source)
    spec = getattr(ds, "env_spec", None)
    found, mismatch = _task_of(getattr(spec, "id", None), dict(getattr(spec, "kwargs", {}) or {}))
    if task is None:
        if found is None:
            raise AiloError(f"Minari dataset {source!r} is of env {getattr(spec, 'id', None)!r}, no ailo task: "
                            f"pass --task")
        task = found
    elif found is not None and found != task:
        raise AiloError(f"Minari dataset {source!r} was recorded on task {found!r}, not {task!r}: pass --task {found}")
    tspec = get_task(task)
    obs, nxt, rets = [], [], []
    for ep in ds.iterate_episodes():
        o = np.asarray(ep.observations, dtype=np.float64)
        if o.ndim != 2 or len(o) < 2:
            continue
        obs.append(o[:-1])
        nxt.append(o[1:])
        rets.append(float(np.sum(ep.rewards)))
    if not obs:
        raise AiloError(f"Minari dataset {source!r} has no episode with a transition of flat observations")
    o, n = np.concatenate(obs), np.concatenate(nxt)
    want = transitions if transitions is not None else tspec.demo_transitions
    if want < 1 or want > len(o):
        raise AiloError(f"asked for {want} transitions of Minari dataset {source!r}, which has {len(o)}: pass "
                        f"--transitions between 1 and {len(o)}")
    idx = np.sort(np.random.default_rng(seed).choice(len(o), want, replace=False))
    mean = float(expert_return) if expert_return is not None else float(np.mean(rets))
    return Demos(o[idx].astype(np.float32), n[idx].astype(np.float32), task, tspec.env_id or task,
                 str(parse_mismatch(mismatch, tspec)), mean, float(np.std(rets)), len(rets), seed,
                 attrs={"minari_dataset": str(source), "pool_transitions": int(len(o))}, source=str(source))


def write_minari(dataset_id: str, episodes: list[dict], task: str, mismatch: str = "none",
                 algorithm_name: str = "ailo expert", seeds: list[int] | None = None, force: bool = False) -> str:
    """Store ``episodes`` (``{"obs", "act", "next_obs", "reward", "terminated"}`` arrays) as the Minari
    dataset ``dataset_id``; returns its folder."""
    minari = _minari()
    import gymnasium as gym
    from minari.data_collector import EpisodeBuffer

    import ailo  # noqa: F401  (registers the ailo/ ids the dataset's env spec names)

    env_id = next(k for k, v in IDS.items() if v == task)
    if dataset_id in minari.list_local_datasets():
        if not force:
            raise AiloError(f"Minari dataset {dataset_id!r} exists: pass another id, or --force to replace it")
        minari.delete_dataset(dataset_id)
    buffers = []
    for k, ep in enumerate(episodes):
        obs = np.concatenate([ep["obs"], ep["next_obs"][-1:]]).astype(np.float32)
        T = len(ep["act"])
        term = np.asarray(ep["terminated"], dtype=bool)
        trunc = np.zeros(T, dtype=bool)
        if not term[-1]:
            trunc[-1] = True
        buffers.append(EpisodeBuffer(id=k, seed=None if seeds is None else int(seeds[k]), observations=list(obs),
                                     actions=list(np.asarray(ep["act"], dtype=np.float32)),
                                     rewards=[float(r) for r in ep["reward"]], terminations=list(term),
                                     truncations=list(trunc)))
    env = gym.make(env_id, mismatch=str(mismatch))
    try:
        try:
            ds = minari.create_dataset_from_buffers(dataset_id, buffers, env=env, algorithm_name=algorithm_name)
        except ValueError as e:
            raise AiloError(f"Minari refused dataset id {dataset_id!r} ({str(e).splitlines()[0][:80]}): use "
                            f"NAMESPACE/NAME-v0, e.g. ailo/hopper-expert-v0") from None
    finally:
        env.close()
    return str(Path(ds.storage.data_path).parent)


__all__ = ["open_dataset", "read_minari", "write_minari"]
