"""The algorithm interface: what one imitation method adds on top of the shared training loop.

:class:`ailo.trainer.Trainer` owns the loop (Algorithm 1's skeleton, shared by every method)::

    batch   = collect(...)                   # roll out the learner in the l-MDP
    m       = algo.update_models(batch)      # discriminators / critics / state classifier
    reward  = algo.reward(batch)             # the reward the learner is trained on, (T, N)
    m      |= algo.update_policy(batch, reward)   # MaxEnt PPO unless the method overrides it
    m      |= algo.after_policy(batch)       # e.g. AILO's advisor update

An algorithm subclasses :class:`Algorithm`, declares its hyperparameters as a dataclass
(``Params``), and implements only what differs. Its networks and optimizers are returned by
``state_dict`` so a checkpoint holds them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.ppo import MaxEntPPO, linear_decay
from ailo.rollout import Batch


@dataclass
class Context:
    """What the trainer hands an algorithm: the shared pieces and the run's RNGs."""

    ppo: MaxEntPPO
    obs_space: gym.Space
    act_space: gym.Space
    rng: np.random.Generator
    torch_gen: torch.Generator
    demos: Demos | None = None
    red: Any = None
    """A frozen :class:`ailo.red.RED` (AILO only)."""
    policy_kind: str = "tanh"
    """The learner's continuous-action policy family (``PPOConfig.policy``), for policies an
    algorithm builds of its own (AILO's advisor)."""
    make_env: Any = None
    """``make_env() -> gym.Env``: a fresh l-MDP env, for diagnostics that probe single steps."""
    task: Any = None
    """The :class:`ailo.tasks.TaskSpec` of the run."""


@dataclass
class NoParams:
    """This algorithm has no hyperparameters of its own."""


class Algorithm:
    name: ClassVar[str] = "base"
    needs_demos: ClassVar[bool] = True
    needs_red: ClassVar[bool] = False
    Params: ClassVar[type] = NoParams

    def __init__(self, ctx: Context, params):
        self.ctx = ctx
        self.p = params

    # -- hooks ----------------------------------------------------------------------------------
    def update_models(self, batch: Batch) -> dict:
        return {}

    def reward(self, batch: Batch) -> np.ndarray:
        raise AiloError(f"algorithm {self.name!r} defines no reward")

    def update_policy(self, batch: Batch, reward: np.ndarray) -> dict:
        return self.ctx.ppo.update(batch, reward, self.ctx.rng)

    def after_policy(self, batch: Batch) -> dict:
        return {}

    def optimizers(self) -> list:
        """``[(optimizer, base_lr), ...]`` of the algorithm's own networks (not PPO's): what
        :meth:`anneal` scales when the algorithm's params set ``lr_anneal``."""
        return []

    def anneal(self, progress: float) -> None:
        """Set every own optimizer's lr to ``base_lr * (1 - progress)`` if ``self.p.lr_anneal``.

        Called by the trainer before each iteration with ``progress = iteration / iterations``
        (the schedule of PPO's ``lr_anneal``), so it depends only on the iteration counter and a
        resumed run follows the same schedule.
        """
        if getattr(self.p, "lr_anneal", False):
            for opt, lr in self.optimizers():
                linear_decay(opt, lr, progress)

    def extra_policies(self) -> dict:
        """Other policies to evaluate in the l-MDP for reporting, as ``{name: (policy, RunningNorm)}``."""
        return {}

    #: Whether :meth:`episode_metrics` wants each evaluation's transitions.
    scores_episodes: ClassVar[bool] = False

    def episode_metrics(self, episodes: list) -> dict:
        """Metrics of one policy's evaluation episodes (``[(obs, next_obs), ...]``), e.g. a score of
        its transitions; the trainer prefixes them with the policy's name."""
        return {}

    def probe(self, policies: dict) -> dict:
        """Diagnostics of the evaluated policies (``{name: (policy, normalize)}``) at evaluation time."""
        return {}

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


def build_params(cls: type, overrides: dict | None) -> Any:
    """Fill ``cls`` (a dataclass) from ``overrides``; keys may use dashes. Values are type-coerced."""
    overrides = dict(overrides or {})
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in overrides.items():
        name = key.replace("-", "_")
        if name not in known:
            raise AiloError(f"unknown parameter {key!r} for this algorithm: use one of "
                            f"{', '.join(n.replace('_', '-') for n in known) or '(none)'}")
        default = getattr(cls(), name)
        kwargs[name] = _coerce(key, value, default, str(known[name].type))
    return cls(**kwargs)


def _coerce(key: str, value, default, annotation: str = ""):
    if default is None:  # an optional field: the annotation says what it holds
        if isinstance(value, str) and value.lower() in ("none", "null", ""):
            return None
        default = next((t() for name, t in (("float", float), ("int", int), ("bool", bool)) if name in annotation),
                       None)
        if default is None:
            return value
    try:
        if isinstance(default, bool):
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError
            return bool(value)
        if isinstance(default, int):
            return int(value)
        if isinstance(default, float):
            return float(value)
        if isinstance(default, tuple):
            if isinstance(value, str):
                return tuple(int(v) for v in value.replace(",", " ").split())
            return tuple(value)
        return type(default)(value) if default is not None else value
    except (TypeError, ValueError):
        raise AiloError(f"parameter {key!r}: {value!r} is not a valid {type(default).__name__}: "
                        f"write e.g. {key}={default}") from None
