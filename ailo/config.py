"""Typed settings: every setting's default, type, bounds and help are declared once, on its field.

A config class is a dataclass whose fields are made with :func:`setting`. :func:`build` fills one
from ``KEY=VALUE`` overrides (strings from the command line or ``params.yaml``, or typed values):
keys may use dashes, unknown keys are errors, values are coerced to the field's type and checked
against its bounds, and non-finite numbers are refused unless the field allows them. Every
failure is an :class:`ailo.errors.AiloError` whose one line names the setting and the fix.
:func:`check` runs the same checks on a config built in code (each config class calls it from
``__post_init__``), so a bad value fails where the config is made, not deep inside a run. A
setting that one mode of a config reads and the others ignore declares it with ``only``: set away
from its default where it is not read, it is refused, and so is naming it at all in what a user wrote
(``build(..., given=True)``), so that no value is silently unused.
"""

from __future__ import annotations

import math
import typing
from dataclasses import MISSING, field, fields
from typing import Any, Callable

from ailo.errors import AiloError


def setting(default: Any, help: str, *, min: float | None = None, max: float | None = None,  # noqa: A002
            min_exclusive: bool = False, choices: tuple | None = None, finite: bool = True,
            optional: bool = False, before: Any = MISSING,
            only: tuple[Callable[[Any], bool], str] | None = None) -> Any:
    """A dataclass field with its help, bounds (``min``/``max``; ``min_exclusive`` for ``> min``),
    allowed ``choices`` and whether ``None`` is allowed (``optional``). ``before``, for a setting
    added after runs were already saved: the value with which it reproduces the versions that
    lacked it (a checkpoint without the setting then resumes where the setting has that value).
    ``only``, for a setting that is read in one mode alone: ``(applies(cfg), "the mode as a user
    writes it")``; :func:`check` refuses a value other than the default where ``applies`` is false."""
    meta = {"help": help, "min": min, "max": max, "min_exclusive": min_exclusive, "choices": choices,
            "finite": finite, "optional": optional, "before": before, "only": only}
    if isinstance(default, (list, dict)):
        raise TypeError("use a tuple for a sequence default")
    return field(default=default, metadata=meta)


def _default(f) -> Any:
    """A field's default as a user types it back: None if it has none, a sequence comma-joined."""
    default = f.default if f.default is not MISSING else None
    return ",".join(str(v) for v in default) if isinstance(default, tuple) else default


def _help(f) -> str:
    """A field's help, with the mode that reads it where it declares one (``only``)."""
    text, only = f.metadata.get("help", ""), f.metadata.get("only")
    return f"{text} Read only with {only[1]}." if only else text


def help_of(cls: type, name: str) -> str:
    """The help text of ``cls.name`` with its default, for ``--help`` and the docs."""
    f = {f.name: f for f in fields(cls)}[name]
    return f"{_help(f)} [default: {_default(f)}]"


def settings_table(cls: type) -> list[tuple[str, str, str]]:
    """``(key, default, help)`` of every setting of ``cls``, in declaration order: what
    ``ailo settings`` prints."""
    rows = []
    for f in fields(cls):
        default = _default(f)
        shown = "none" if default is None else str(default).lower() if isinstance(default, bool) else str(default)
        rows.append((f.name.replace("_", "-"), shown, _help(f)))
    return rows


def values_before(cfg: Any) -> dict:
    """``{field name: value}`` of the settings of ``cfg`` declared with ``before``: what a
    checkpoint written before each existed ran with, as :func:`to_dict` writes values (tuples as lists)."""
    return {f.name: list(v) if isinstance(v := f.metadata["before"], tuple) else v for f in fields(cfg)
            if f.metadata.get("before", MISSING) is not MISSING}


def keys_of(cls: type) -> list[str]:
    return [f.name.replace("_", "-") for f in fields(cls)]


def _kind(cls: type, f) -> type:
    hints = typing.get_type_hints(cls)
    t = hints.get(f.name, type(f.default))
    args = [a for a in typing.get_args(t) if a is not type(None)]
    if args:
        t = args[0]
    origin = typing.get_origin(t)
    return origin or t


def _coerce(cls: type, f, value: Any) -> Any:
    key = f.name.replace("_", "-")
    meta = f.metadata
    kind = _kind(cls, f)
    if value is None or (meta.get("optional") and isinstance(value, str)
                         and value.strip().lower() in ("none", "null", "")):
        if meta.get("optional"):
            return None
        raise AiloError(f"setting {key!r} cannot be none: give a {kind.__name__}, e.g. {key}={f.default}")
    try:
        if kind is bool:
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text in ("1", "true", "yes", "on"):
                return True
            if text in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if kind is int:
            if isinstance(value, bool):
                raise ValueError
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(str(value).strip()) if isinstance(value, str) else int(value)
        if kind is float:
            if isinstance(value, bool):
                raise ValueError
            return float(value)
        if kind is tuple:
            items = value.replace(",", " ").split() if isinstance(value, str) else list(value)
            elem = type(f.default[0]) if isinstance(f.default, tuple) and f.default else int
            return tuple(elem(v) for v in items)
        if kind is str:
            return str(value).strip()
        return value
    except (TypeError, ValueError):
        example = ",".join(map(str, f.default)) if isinstance(f.default, tuple) else f.default
        raise AiloError(f"setting {key!r}: {value!r} is not a valid {kind.__name__}: write e.g. {key}={example}") from None


def check_field(f, value: Any) -> None:
    key = f.name.replace("_", "-")
    meta = f.metadata
    if value is None:
        if not meta.get("optional", False):
            raise AiloError(f"setting {key!r} cannot be none: give a value, e.g. {key}={f.default}")
        return
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if isinstance(v, float) and meta.get("finite", True) and not math.isfinite(v):
            raise AiloError(f"setting {key!r} is {v}: give a finite number, e.g. {key}={f.default}")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            lo, hi = meta.get("min"), meta.get("max")
            if lo is not None and (v < lo or (meta.get("min_exclusive") and v <= lo)):
                rel = ">" if meta.get("min_exclusive") else ">="
                raise AiloError(f"setting {key!r} is {v}: it must be {rel} {lo:g}")
            if hi is not None and v > hi:
                raise AiloError(f"setting {key!r} is {v}: it must be <= {hi:g}")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise AiloError(f"setting {key!r} is {value!r}: use one of {', '.join(map(str, choices))}")
    if isinstance(value, tuple) and not value and f.default:
        raise AiloError(f"setting {key!r} is empty: give at least one value, e.g. {key}={','.join(map(str, f.default))}")


def _unread(f, value: Any, only: tuple) -> AiloError:
    key = f.name.replace("_", "-")
    shown = ",".join(map(str, value)) if isinstance(value, (tuple, list)) else value
    return AiloError(f"setting {key}={shown} is not read without {only[1]}: drop it, or also set {only[1]}")


def check(cfg: Any) -> None:
    """Check every field of a config instance against its declaration, then that no setting is set
    where it is not read (``only``)."""
    for f in fields(cfg):
        if f.metadata:
            check_field(f, getattr(cfg, f.name))
    for f in fields(cfg):
        only = f.metadata.get("only")
        value = getattr(cfg, f.name)
        if only is not None and value != f.default and not only[0](cfg):
            raise _unread(f, value, only)


def build(cls: type, overrides: dict | None = None, what: str | None = None, given: bool = False) -> Any:
    """``cls`` filled from ``overrides`` (``{key: value}``, dashes or underscores), checked.

    ``given``: the overrides are what a user wrote (a command line, a grid, params.yaml), so a setting
    named there where its mode does not read it is refused even at its default value: naming it says
    the user expects it to act. A stored config, which names every field, is built without it."""
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in (overrides or {}).items():
        name = str(key).strip().replace("-", "_")
        if name not in known:
            raise AiloError(f"unknown setting {key!r}{f' for {what}' if what else ''}: use one of "
                            f"{', '.join(keys_of(cls)) or '(none)'}")
        kwargs[name] = _coerce(cls, known[name], value)
    cfg = cls(**kwargs)
    if given:
        for name, value in kwargs.items():
            only = known[name].metadata.get("only")
            if only is not None and not only[0](cfg):
                raise _unread(known[name], value, only)
    return cfg


def to_dict(cfg: Any) -> dict:
    """A JSON-able dict of a config (tuples as lists)."""
    out = {}
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


__all__ = ["build", "check", "check_field", "help_of", "keys_of", "setting", "settings_table", "to_dict", "values_before"]
