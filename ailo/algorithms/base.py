"""The algorithm interface: what one imitation method adds on top of the shared training loop.

:class:`ailo.trainer.Trainer` owns the loop (Algorithm 1's skeleton, shared by every method)::

    batch   = collect(...)                   # roll out the learner in the l-MDP
    m       = algo.update_models(batch)      # discriminators / critics / state classifier
    reward  = algo.reward(batch)             # the reward the learner is trained on, (T, N)
    m      |= algo.update_policy(batch, reward)   # MaxEnt PPO unless the method overrides it
    m      |= algo.after_policy(batch)       # e.g. AILO's advisor update

An algorithm subclasses :class:`Algorithm`, declares its hyperparameters as a dataclass
(``Params``), the inputs it needs (``requires``), the attributes that make up its state
(``state``, saved and restored generically) and implements only what differs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from ailo.config import build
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
    """A frozen :class:`ailo.red.RED`, for algorithms that require ``"red"``."""
    policy_kind: str = "tanh"
    """The learner's continuous-action policy family (``PPOConfig.policy``), for policies an
    algorithm builds of its own (AILO's advisor)."""
    make_env: Any = None
    """``make_env() -> gym.Env``: a fresh l-MDP env, for diagnostics that probe single steps."""
    task: Any = None
    """The :class:`ailo.tasks.TaskSpec` of the run."""
    gamma: float = 0.99
    """The learner's discount factor (``PPOConfig.gamma``)."""


@dataclass
class NoParams:
    """This algorithm has no hyperparameters of its own."""


#: What each input an algorithm may require is, and how a user provides it.
INPUTS = {"demos": "expert demonstrations: pass --demos FILE.h5",
          "red": "a pretrained RED: run `ailo pretrain-red` and pass --red DIR"}


class Algorithm:
    name: ClassVar[str] = "base"
    Params: ClassVar[type] = NoParams
    requires: ClassVar[tuple[str, ...]] = ("demos",)
    """Inputs the trainer must pass (keys of :data:`INPUTS`)."""
    true_reward: ClassVar[bool] = False
    """Trains on the env's own reward (the RL oracle, experts): selecting the best policy by its
    evaluation return is then legitimate, and the run keeps ``best_policy/``."""
    state: ClassVar[tuple[str, ...]] = ()
    """Attributes saved by :meth:`state_dict`: modules, optimizers and anything with a
    ``state_dict``; arrays, numbers, lists and ``None`` are saved as they are."""
    scores_episodes: ClassVar[bool] = False
    """Whether :meth:`episode_metrics` wants each evaluation's transitions."""

    def __init__(self, ctx: Context, params):
        self.ctx = ctx
        self.p = params
        self._optimizers: list[tuple[torch.optim.Optimizer, float]] = []

    # -- hooks ----------------------------------------------------------------------------------
    def update_models(self, batch: Batch) -> dict:
        return {}

    def reward(self, batch: Batch) -> np.ndarray:
        raise AiloError(f"algorithm {self.name!r} defines no reward")

    def update_policy(self, batch: Batch, reward: np.ndarray) -> dict:
        return self.ctx.ppo.update(batch, reward, self.ctx.rng)

    def after_policy(self, batch: Batch) -> dict:
        return {}

    # -- the algorithm's own optimizers -----------------------------------------------------------
    def adam(self, module: torch.nn.Module, lr: float) -> torch.optim.Optimizer:
        """An Adam optimizer for one of the algorithm's own networks, registered for :meth:`anneal`."""
        return self.own_optimizer(torch.optim.Adam(module.parameters(), lr=lr), lr)

    def own_optimizer(self, opt: torch.optim.Optimizer, lr: float) -> torch.optim.Optimizer:
        """Register an optimizer of one of the algorithm's own networks (base lr ``lr``) for :meth:`anneal`."""
        self._optimizers.append((opt, float(lr)))
        return opt

    def optimizers(self) -> list:
        """``[(optimizer, base_lr), ...]`` of the algorithm's own networks (not PPO's)."""
        return list(self._optimizers)

    def anneal(self, progress: float) -> None:
        """Set every own optimizer's lr to ``base_lr * (1 - progress)`` if ``self.p.lr_anneal``.

        Called by the trainer before each iteration with ``progress = iteration / iterations``
        (the schedule of PPO's ``lr_anneal``), so it depends only on the iteration counter and a
        resumed run follows the same schedule.
        """
        if getattr(self.p, "lr_anneal", False):
            for opt, lr in self.optimizers():
                linear_decay(opt, lr, progress)

    # -- reporting ------------------------------------------------------------------------------
    def extra_policies(self) -> dict:
        """Other policies to evaluate in the l-MDP for reporting, as ``{name: (policy, RunningNorm)}``."""
        return {}

    def episode_metrics(self, episodes: list) -> dict:
        """Metrics of one policy's evaluation episodes (``[(obs, next_obs), ...]``), e.g. a score of
        its transitions; the trainer prefixes them with the policy's name."""
        return {}

    def probe(self, policies: dict) -> dict:
        """Diagnostics of the evaluated policies (``{name: (policy, normalize)}``) at evaluation time."""
        return {}

    # -- state ----------------------------------------------------------------------------------
    def computations(self) -> dict:
        """``{name: version}`` of computations that changed between versions with no setting to choose
        the old one. The trainer's fingerprint holds them, so a checkpoint written before a change (it
        lacks the name, or has another version) is refused instead of resumed under the new one."""
        return {}

    def state_dict(self) -> dict:
        out = {}
        for name in self.state:
            obj = getattr(self, name)
            out[name] = obj.state_dict() if hasattr(obj, "state_dict") else obj
        return out

    def load_state_dict(self, state: dict) -> None:
        for name in self.state:
            obj = getattr(self, name)
            if hasattr(obj, "load_state_dict"):
                obj.load_state_dict(state[name])
            else:
                setattr(self, name, state[name])


def build_params(cls: type, overrides: dict | None, what: str = "this algorithm", given: bool = False) -> Any:
    """``cls`` (a config dataclass) filled from ``overrides`` and checked (:func:`ailo.config.build`;
    ``given``: the overrides are what a user wrote)."""
    return build(cls, overrides, what=what, given=given)
