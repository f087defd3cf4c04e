"""Safe, atomic persistence of nested training state.

A state is any nesting of dicts/lists of tensors, NumPy arrays and JSON scalars (a module's or an
optimizer's ``state_dict``, RNG states, counters). :func:`save_state` splits it into

* ``<name>.safetensors``: every tensor/array, under its path in the nesting, and
* ``<name>.json``: the rest, with each tensor replaced by a reference to its key.

Nothing is pickled, so loading cannot run arbitrary code. Every file is written to a temporary
name in the same folder and renamed into place (:func:`atomic_write`), so a killed process never
leaves a half-written artifact behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load, save

from ailo.errors import AiloError

FORMAT_VERSION = 1
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextmanager
def atomic_write(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix + ".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():
            os.chmod(tmp_path, 0o666 & ~_UMASK)     # mkstemp makes 0600; outputs get the usual mode
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it replaces ``path`` as a whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_UMASK)              # mkdtemp makes 0700; outputs get the usual mode
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


@contextmanager
def atomic_files(folder: str | Path) -> Iterator[Path]:
    """Yield a temporary folder; on success each file in it replaces its namesake in ``folder``
    (one atomic rename per file) and other files already in ``folder`` stay."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=folder))
    try:
        yield tmp
        for f in sorted(tmp.iterdir()):
            dst = folder / f.name
            if f.is_dir() and dst.is_dir():          # a folder of outputs is replaced as a whole
                old = Path(tempfile.mkdtemp(prefix=f".{f.name}.", suffix=".old", dir=folder))
                os.replace(dst, old / f.name)
                os.replace(f, dst)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(f, dst)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_json(path: str | Path, obj: Any) -> None:
    with atomic_write(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def _split(obj: Any, prefix: str, tensors: dict[str, torch.Tensor]) -> Any:
    if isinstance(obj, torch.Tensor):
        tensors[prefix] = obj.detach().cpu().contiguous().clone()
        return {"__tensor__": prefix}
    if isinstance(obj, np.ndarray):
        tensors[prefix] = torch.from_numpy(np.ascontiguousarray(obj).copy())
        return {"__ndarray__": prefix}
    if isinstance(obj, dict):
        if any(not isinstance(k, str) for k in obj):
            return {"__intkeys__": {str(k): _split(v, f"{prefix}/{k}", tensors) for k, v in obj.items()}}
        return {k: _split(v, f"{prefix}/{k}", tensors) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_split(v, f"{prefix}/{i}", tensors) for i, v in enumerate(obj)]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def _join(obj: Any, tensors: dict[str, torch.Tensor]) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {"__tensor__"}:
            return tensors[obj["__tensor__"]]
        if set(obj) == {"__ndarray__"}:
            return tensors[obj["__ndarray__"]].numpy()
        if set(obj) == {"__intkeys__"}:
            return {int(k): _join(v, tensors) for k, v in obj["__intkeys__"].items()}
        return {k: _join(v, tensors) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_join(v, tensors) for v in obj]
    return obj


def save_state(folder: str | Path, name: str, state: dict, kind: str, versioned: bool = False) -> None:
    """Write ``state`` as a tensor file and ``folder/name.json``, which names the tensor file and its
    SHA-256 and is written last (its atomic rename commits the pair).

    ``versioned`` (checkpoints, rewritten in place): each save writes a new ``name.<id>.safetensors``
    and removes the older ones only after the JSON that points at the new one is in place, so a
    process killed at any moment leaves either the old pair or the new one, never a mix.
    """
    folder = Path(folder)
    tensors: dict[str, torch.Tensor] = {}
    skeleton = _split(state, "s", tensors)
    blob = save(tensors)
    fname = f"{name}.{uuid.uuid4().hex[:12]}.safetensors" if versioned else f"{name}.safetensors"
    with atomic_write(folder / fname) as tmp:
        tmp.write_bytes(blob)
    write_json(folder / f"{name}.json", {"format": FORMAT_VERSION, "kind": kind, "tensors": fname,
                                         "sha256": hashlib.sha256(blob).hexdigest(), "state": skeleton})
    if versioned:
        for old in folder.glob(f"{name}.*.safetensors"):
            if old.name != fname:
                old.unlink(missing_ok=True)


def load_state(folder: str | Path, name: str, kind: str) -> dict:
    """Inverse of :func:`save_state`; raises :class:`AiloError` naming the problem and the fix."""
    folder = Path(folder)
    meta_path = folder / f"{name}.json"
    if not meta_path.is_file():
        raise AiloError(f"{meta_path} is missing: point to a folder written by ailo ({kind})")
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise AiloError(f"{meta_path} is not valid JSON: the {kind} is corrupt, re-create it") from None
    if not isinstance(meta, dict) or meta.get("kind") != kind:
        got = meta.get("kind") if isinstance(meta, dict) else None
        raise AiloError(f"{folder} holds a {got or 'different'} artifact, not a {kind}: pass a {kind} folder")
    if meta.get("format") != FORMAT_VERSION:
        raise AiloError(f"{folder} has format {meta.get('format')}, this ailo reads {FORMAT_VERSION}: "
                        f"re-create it with this version")
    fname = meta.get("tensors", f"{name}.safetensors")
    if not isinstance(fname, str) or "/" in fname or not fname.startswith(name):
        raise AiloError(f"{meta_path} names no valid tensor file: the {kind} is corrupt, re-create it")
    tensor_path = folder / fname
    if not tensor_path.is_file():
        raise AiloError(f"{tensor_path} is missing: the {kind} is incomplete, re-create it")
    blob = tensor_path.read_bytes()
    if "sha256" in meta and hashlib.sha256(blob).hexdigest() != meta["sha256"]:
        raise AiloError(f"{tensor_path} does not match the checksum in {meta_path.name}: the {kind} is torn or "
                        f"corrupt, re-create it")
    try:
        tensors = load(blob)
    except (SafetensorError, OSError, ValueError) as e:
        raise AiloError(f"{tensor_path} cannot be read ({str(e).splitlines()[0][:80]}): the {kind} is corrupt, "
                        f"re-create it") from None
    try:
        return _join(meta["state"], tensors)
    except (KeyError, TypeError) as e:
        raise AiloError(f"{folder}: {kind} entry {e} missing or malformed: it is corrupt, re-create it") from None
