"""Expert demonstrations: the HDF5 schema (docs/data-format.md), a writer and a validating reader.

Layout (schema version 1)::

    /observations        float32 [N, obs_dim]   s
    /next_observations   float32 [N, obs_dim]   s'   (same episode as s, always)
    attrs: schema_version, task, env_id, mismatch (of the e-MDP), expert_return_mean,
           expert_return_std (the normalizer), expert_episodes, n_rollouts, seed,
           library_versions (JSON)

Reading validates everything and raises :class:`ailo.errors.AiloError` with one line that names
the problem and the fix. Minari datasets are read (and written) through minari's own API by
:mod:`ailo.minari_io`; :func:`load_demos` takes either.
"""

from __future__ import annotations

import json
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ailo.checkpoint import atomic_write
from ailo.errors import AiloError
from ailo.nets import RunningNorm
from ailo.outputs import check_input_file
from ailo.tasks import TASKS, get_task, parse_mismatch

SCHEMA_VERSION = 1
REQUIRED_ATTRS = ("schema_version", "task", "env_id", "mismatch", "expert_return_mean", "expert_return_std",
                  "n_rollouts", "seed", "library_versions")


def cpu_name() -> str:
    """The CPU's model name (Linux's ``/proc/cpuinfo``, else what :mod:`platform` says, else "unknown"):
    a seeded run on another CPU kind need not repeat its numbers bit for bit."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine() -> dict:
    """The CPU kind and core count this process runs on (a run's ``config.json`` records them beside
    its library versions; the demonstrations' file does not, so that it stays byte-identical across
    machines that compute it alike)."""
    return {"cpu": cpu_name(), "cores": str(os.cpu_count())}


def library_versions() -> dict:
    import gymnasium
    import mujoco
    import torch

    import ailo

    return {"ailo": ailo.__version__, "python": platform.python_version(), "numpy": np.__version__,
            "torch": torch.__version__, "mujoco": mujoco.__version__, "gymnasium": gymnasium.__version__,
            "h5py": h5py.__version__}


@dataclass(frozen=True)
class Demos:
    """Validated expert transitions; immutable (arrays are read-only)."""

    observations: np.ndarray
    next_observations: np.ndarray
    task: str
    env_id: str
    mismatch: str
    expert_return_mean: float
    expert_return_std: float
    n_rollouts: int
    seed: int
    attrs: dict = field(default_factory=dict, compare=False)
    source: str = ""

    def __post_init__(self):
        o, n = self.observations, self.next_observations
        where = self.source or "demonstrations"
        if o.ndim != 2 or n.ndim != 2 or o.shape != n.shape:
            raise AiloError(f"{where}: observations {o.shape} and next_observations {n.shape} must both be "
                            f"[N, obs_dim] of the same shape: re-collect with `ailo collect-expert`")
        if o.shape[0] == 0:
            raise AiloError(f"{where}: holds no transitions: re-collect with `ailo collect-expert`")
        if not (np.isfinite(o).all() and np.isfinite(n).all()):
            raise AiloError(f"{where}: observations contain NaN or inf: re-collect with `ailo collect-expert`")
        if not np.isfinite(self.expert_return_mean) or not np.isfinite(self.expert_return_std):
            raise AiloError(f"{where}: expert_return_mean/std is not finite: re-collect with `ailo collect-expert`")
        if self.expert_return_mean == 0:
            raise AiloError(f"{where}: expert_return_mean is 0, so no return can be normalized by it: re-collect with "
                            f"`ailo collect-expert`")
        o.flags.writeable = False
        n.flags.writeable = False

    def __len__(self) -> int:
        return self.observations.shape[0]

    @property
    def obs_dim(self) -> int:
        return self.observations.shape[1]

    def state_normalizer(self, min_std: float = 1e-2) -> RunningNorm:
        """Fixed normalizer from the demonstrations' states (s and s'), std floored at ``min_std``.

        Reward networks, the state classifier and RED all see states through it, so their inputs
        do not drift while the learner's running normalizer adapts.
        """
        norm = RunningNorm(self.obs_dim)
        norm.update(np.concatenate([self.observations, self.next_observations]).astype(np.float64))
        norm.floor_std(min_std)
        return norm

    def digest(self) -> str:
        """SHA-256 of the transitions and the normalizer: what a run trained on them depends on."""
        import hashlib

        h = hashlib.sha256()
        for a in (self.observations, self.next_observations):
            h.update(np.ascontiguousarray(a, dtype=np.float32).tobytes())
        h.update(repr((self.task, float(self.expert_return_mean))).encode())
        return h.hexdigest()

    def check_distinct(self, minimum: int) -> None:
        """Fail unless there are at least ``minimum`` distinct transitions, and the states vary."""
        pairs = np.concatenate([self.observations, self.next_observations], axis=1)
        distinct = len(np.unique(pairs, axis=0))
        where = self.source or "demonstrations"
        if distinct < minimum:
            raise AiloError(f"{where} hold {distinct} distinct transition{'s' if distinct != 1 else ''}; at least "
                            f"{minimum} are needed: collect more with `ailo collect-expert --transitions N`")
        if float(np.concatenate([self.observations, self.next_observations]).std(0).max()) == 0.0:
            raise AiloError(f"{where}: every state is the same: collect demonstrations of a moving expert")

    def check_task(self, task: str, obs_dim: int | None = None) -> None:
        """Fail unless these demonstrations belong to ``task`` (and have its observation width)."""
        if self.task != task:
            raise AiloError(f"{self.source or 'demonstrations'} were recorded on task {self.task!r}, not {task!r}: "
                            f"pass --task {self.task} or demonstrations of {task}")
        if obs_dim is not None and obs_dim != self.obs_dim:
            raise AiloError(f"{self.source or 'demonstrations'} have obs_dim {self.obs_dim} but task {task!r} has "
                            f"{obs_dim}: re-collect them with this version of the task")


def write_demos(path: str | Path, observations: np.ndarray, next_observations: np.ndarray, *, task: str,
                mismatch: str, expert_return_mean: float, expert_return_std: float, n_rollouts: int, seed: int,
                expert_episodes: int | None = None, extra: dict | None = None) -> None:
    """Validate and write a demonstration file atomically (temp file, then rename)."""
    spec = get_task(task)
    demos = Demos(np.asarray(observations, dtype=np.float32), np.asarray(next_observations, dtype=np.float32),
                  task, spec.env_id or task, str(parse_mismatch(mismatch, spec)), float(expert_return_mean),
                  float(expert_return_std), int(n_rollouts), int(seed), source=str(path))
    with atomic_write(path, suffix=".h5") as tmp:
        with h5py.File(tmp, "w") as f:
            f.create_dataset("observations", data=demos.observations)
            f.create_dataset("next_observations", data=demos.next_observations)
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["task"] = demos.task
            f.attrs["env_id"] = demos.env_id
            f.attrs["mismatch"] = demos.mismatch
            f.attrs["expert_return_mean"] = demos.expert_return_mean
            f.attrs["expert_return_std"] = demos.expert_return_std
            f.attrs["expert_episodes"] = int(expert_episodes if expert_episodes is not None else n_rollouts)
            f.attrs["n_rollouts"] = demos.n_rollouts
            f.attrs["seed"] = demos.seed
            f.attrs["library_versions"] = json.dumps(library_versions())
            for k, v in (extra or {}).items():
                f.attrs[k] = v


def _attr(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_demos(path: str | Path) -> Demos:
    """Read and validate a demonstration file written by :func:`write_demos`."""
    path = Path(path)
    fix = "re-create it with `ailo collect-expert`"
    check_input_file(path, "demonstration file", "pass the .h5 written by `ailo collect-expert`")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise AiloError(f"{path} is not a readable HDF5 file (corrupt or truncated): {fix}") from None
    with f:
        missing = [k for k in ("observations", "next_observations") if k not in f]
        if missing:
            if "data" in f or any(k.startswith("episode_") for k in f):
                raise AiloError(f"{path} looks like a file of a Minari dataset: pass the dataset's id or folder "
                                f"instead (pip install 'ailo[minari]')")
            raise AiloError(f"{path} has no dataset {missing[0]!r}: {fix}")
        attrs = {k: _attr(v) for k, v in f.attrs.items()}
        lacking = [k for k in REQUIRED_ATTRS if k not in attrs]
        if lacking:
            raise AiloError(f"{path} lacks attribute {lacking[0]!r}: {fix}")
        if attrs["schema_version"] != SCHEMA_VERSION:
            raise AiloError(f"{path} has schema version {attrs['schema_version']}, this ailo reads "
                            f"{SCHEMA_VERSION}: {fix}")
        if not isinstance(attrs["task"], str) or attrs["task"] not in TASKS:
            raise AiloError(f"{path} is for unknown task {attrs['task']!r}: use demonstrations of "
                            f"{', '.join(TASKS)}")
        ds_o, ds_n = f["observations"], f["next_observations"]
        for ds in (ds_o, ds_n):
            if not isinstance(ds, h5py.Dataset) or ds.dtype.kind != "f":
                raise AiloError(f"{path}: {ds.name} must be a float dataset: {fix}")
        obs = np.asarray(ds_o[()], dtype=np.float32)
        nxt = np.asarray(ds_n[()], dtype=np.float32)
    try:
        mm = str(parse_mismatch(str(attrs["mismatch"]), attrs["task"]))
    except AiloError as e:
        raise AiloError(f"{path}: bad mismatch attribute ({e})") from None
    typed = {}
    for key, kind in (("expert_return_mean", float), ("expert_return_std", float), ("n_rollouts", int), ("seed", int)):
        try:
            typed[key] = kind(attrs[key])
        except (TypeError, ValueError):
            raise AiloError(f"{path}: attribute {key!r} is {attrs[key]!r}, not a number: {fix}") from None
    if str(attrs["env_id"]) != (TASKS[attrs["task"]].env_id or attrs["task"]):
        raise AiloError(f"{path}: env_id {attrs['env_id']!r} is not task {attrs['task']!r}'s "
                        f"({TASKS[attrs['task']].env_id}): {fix}")
    return Demos(obs, nxt, attrs["task"], str(attrs["env_id"]), mm, typed["expert_return_mean"],
                 typed["expert_return_std"], typed["n_rollouts"], typed["seed"], attrs=attrs, source=str(path))


def load_demos(source: str | Path, task: str | None = None, transitions: int | None = None,
               expert_return: float | None = None, seed: int = 0) -> Demos:
    """Demonstrations from an ailo HDF5 file, or from a Minari dataset (its id, or its folder):
    ``transitions`` pairs subsampled from its episodes, normalized by the mean episode return unless
    ``expert_return`` is given (:func:`ailo.minari_io.read_minari`). ``task`` checks (or, for Minari,
    names) the task."""
    path = Path(source)
    if path.is_file() or (path.suffix in (".h5", ".hdf5") and not path.is_dir()):
        if expert_return is not None or transitions is not None:
            raise AiloError(f"{source} is an ailo demonstration file: --transitions and --expert-return apply to "
                            f"Minari datasets only (collect-expert sets them for ailo files)")
        d = read_demos(path)
        if task is not None:
            d.check_task(task)
        return d
    from ailo.minari_io import read_minari

    return read_minari(source, task=task, transitions=transitions, expert_return=expert_return, seed=seed)
