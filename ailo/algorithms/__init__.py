"""Algorithm registry: ``--algo NAME`` looks the class up here; :func:`register` adds one."""

from __future__ import annotations

from ailo.algorithms.base import Algorithm, Context, build_params
from ailo.errors import AiloError

_REGISTRY: dict[str, type[Algorithm]] = {}
_LOADED = False


def register(cls: type[Algorithm]) -> type[Algorithm]:
    """Make ``cls`` available as ``--algo cls.name`` (usable as a class decorator)."""
    _REGISTRY[cls.name] = cls
    return cls


def _builtin() -> None:
    """Load the built-in algorithms and the plugins' (once). Classes registered before that keep
    their names, after the built-ins in the order of reports."""
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    registered_first = dict(_REGISTRY)
    _REGISTRY.clear()
    from ailo.algorithms.ailo import AILO
    from ailo.algorithms.bco import BCO
    from ailo.algorithms.gaifo import GAIfO
    from ailo.algorithms.i2l import I2L
    from ailo.algorithms.rl import RL
    from ailo.algorithms.vail import VAIL

    for cls in (GAIfO, VAIL, I2L, BCO, AILO, RL):     # the order of reports
        register(cls)
    from importlib.metadata import entry_points

    for ep in entry_points(group="ailo.algorithms"):   # other packages' algorithms (docs/extending.md)
        try:
            register(ep.load())
        except Exception as e:  # noqa: BLE001 - a broken plugin must not break the built-in algorithms
            import warnings

            warnings.warn(f"ailo: algorithm plugin {ep.name!r} failed to load: {e}", RuntimeWarning, stacklevel=2)
    _REGISTRY.update(registered_first)


def algorithm_names() -> list[str]:
    """Registered algorithms, the built-in ones in the order reports list them."""
    _builtin()
    return list(_REGISTRY)


def get_algorithm(name: str) -> type[Algorithm]:
    _builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise AiloError(f"unknown algorithm {name!r}: use one of {', '.join(_REGISTRY)}") from None


__all__ = ["Algorithm", "Context", "build_params", "get_algorithm", "algorithm_names", "register"]
