"""Where a command may write: no user file is ever deleted, moved or overwritten.

Every output folder a stage writes carries an owner file, ``.ailo.json``, naming the kind of
artifact and the files it consists of. A stage writes into a path only if

* it does not exist (it is created), or
* it is a folder that is empty, or that this kind of stage wrote before (its owner file says so), or
* the user passes ``--force``: then the stage writes its own files into the folder and replaces
  only those (the ones its owner file lists, and its own names), never anything else.

A path that is a file, or lies under a file, is refused. An output *file* (demonstrations, an
evaluation's JSON) replaces only a file of its own kind. Every refusal is an
:class:`ailo.errors.AiloError` whose one line says which path and what to do.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
from pathlib import Path

from ailo.errors import AiloError

OWNER = ".ailo.json"


def _under_a_file(path: Path) -> Path | None:
    for parent in path.parents:
        if parent.exists():
            return parent if not parent.is_dir() else None
    return None


def owner(folder: Path) -> dict | None:
    """The owner record of an ailo output folder (None if there is none or it is unreadable)."""
    try:
        data = json.loads((Path(folder) / OWNER).read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) and "kind" in data else None


def claim_folder(out: str | Path, kind: str, force: bool = False, keep: bool = False) -> Path:
    """Check that ``out`` may receive a ``kind`` artifact; returns it as a Path (not yet created).

    ``keep``: the caller continues what is there (``--resume``) and needs the folder as it is.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise AiloError(f"--out {out} is a file: pass a folder path (ailo never overwrites a file it did not write)")
    blocker = _under_a_file(out)
    if blocker is not None:
        raise AiloError(f"--out {out} lies under the file {blocker}: pass a path in a folder")
    if not out.exists() or not any(out.iterdir()):
        return out
    rec = owner(out)
    if rec is None:
        if force:
            return out
        raise AiloError(f"--out {out} is a folder of other files: pass a new or empty folder, or --force to write "
                        f"ailo's files into it (only those are replaced)")
    if rec["kind"] != kind and not force:
        raise AiloError(f"--out {out} holds an ailo {rec['kind']} artifact, not a {kind}: pass another --out, or "
                        f"--force to replace it")
    return out


def finished_run(out: Path) -> dict | None:
    """The owner record of a run folder that already holds results (a checkpoint or metrics)."""
    rec = owner(out)
    if rec is None:
        return None
    if any((out / name).exists() for name in ("checkpoint", "metrics.json", "policy")):
        return rec
    return None


def remove_own(out: Path, names) -> None:
    """Delete the listed entries of ``out`` that ailo wrote (named in its owner record or given)."""
    rec = owner(out) or {}
    for name in set(names) | set(rec.get("files", [])):
        if not name or "/" in name or name in (".", ".."):
            continue
        p = out / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif p.exists() or p.is_symlink():
            p.unlink()


def write_owner(out: Path, kind: str, files, **detail) -> None:
    from ailo.checkpoint import write_json

    write_json(Path(out) / OWNER, {"kind": kind, "files": sorted(set(files)), **detail})


def check_output_file(path: str | Path, is_own, what: str, force: bool = False) -> Path:
    """Refuse to overwrite a file that is not a ``what`` written by ailo (``is_own(path) -> bool``)."""
    path = Path(path)
    if path.is_dir():
        raise AiloError(f"--out {path} is a folder: pass a file path")
    blocker = _under_a_file(path)
    if blocker is not None:
        raise AiloError(f"--out {path} lies under the file {blocker}: pass a path in a folder")
    if path.exists() and not force and not is_own(path):
        raise AiloError(f"--out {path} exists and is not {what}: pass another path, or --force to replace it")
    return path


def check_input_file(path: str | Path, what: str, fix: str) -> Path:
    """Refuse an input that does not exist, is a folder, or is not a regular file (a FIFO or a
    device would block or stream forever)."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise AiloError(f"{what} {path} does not exist: {fix}") from None
    except OSError as e:
        raise AiloError(f"{what} {path} cannot be read ({e.strerror}): {fix}") from None
    if stat.S_ISDIR(st.st_mode):
        raise AiloError(f"{path} is a folder, not a {what}: {fix}")
    if not stat.S_ISREG(st.st_mode):
        raise AiloError(f"{path} is not a regular file (a pipe or a device): {fix}")
    return path


__all__ = ["OWNER", "check_input_file", "check_output_file", "claim_folder", "finished_run", "owner", "remove_own",
           "write_owner"]
