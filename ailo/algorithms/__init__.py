"""Algorithm registry: ``--algo NAME`` looks the class up here."""

from __future__ import annotations

from ailo.algorithms.base import Algorithm, Context, build_params
from ailo.errors import AiloError


def _registry() -> dict[str, type[Algorithm]]:
    from ailo.algorithms.rl import RL

    algos: dict[str, type[Algorithm]] = {"rl": RL}
    for module, cls in (("ailo", "AILO"), ("gaifo", "GAIfO"), ("vail", "VAIL"), ("bco", "BCO"), ("i2l", "I2L")):
        try:
            mod = __import__(f"ailo.algorithms.{module}", fromlist=[cls])
        except ModuleNotFoundError as e:
            if e.name != f"ailo.algorithms.{module}":
                raise
            continue
        algos[module] = getattr(mod, cls)
    return algos


def algorithm_names() -> list[str]:
    return list(_registry())


def get_algorithm(name: str) -> type[Algorithm]:
    algos = _registry()
    try:
        return algos[name]
    except KeyError:
        raise AiloError(f"unknown algorithm {name!r}: use one of {', '.join(algos)}") from None


__all__ = ["Algorithm", "Context", "build_params", "get_algorithm", "algorithm_names"]
