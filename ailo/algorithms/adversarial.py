"""The adversarial family's life cycle, shared by GAIfO, VAIL, I2L and AILO's reward nets.

:class:`Adversarial` owns what every discriminator-based method repeats: the demonstrations'
fixed state normalizer, building nets of the shared reward-net family, their optimizers
(registered for ``lr_anneal``), one training call per net and iteration, and the learner's reward
from a logit. A method subclasses it, lists its ``state`` and implements :meth:`build` (its nets
and fixed expert inputs), :meth:`update_models` and :meth:`reward` (docs/extending.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from ailo.algorithms.base import Algorithm, Context
from ailo.config import check, setting
from ailo.rewards import REWARD_FORMS, DiscStats, Discriminator, reward_from_logits, train_classifier
from ailo.rollout import Batch


@dataclass
class DiscParams:
    """The discriminator / reward network family: the same defaults for every adversarial method."""

    disc_lr: float = setting(1e-4, "Adam learning rate of the discriminator.", min=0.0)
    disc_updates: int = setting(5, "Discriminator gradient steps per iteration.", min=1)
    disc_batch: int = setting(128, "Rows of each class (real, fake) per discriminator minibatch, drawn with "
                                   "replacement.", min=1)
    disc_hidden: tuple = setting((128, 128, 128), "Hidden layers of the discriminator MLP (tanh).", min=1)
    gp_coef: float = setting(10.0, "Weight of the R1 gradient penalty on the real samples (gp-coef / 2 E||grad||^2).",
                             min=0.0)
    reward_form: str = setting("airl", "Learner reward from the discriminator's logit: airl (the logit), gail "
                                       "(softplus, > 0) or logd (log D, < 0); docs/reward-forms.md.", choices=REWARD_FORMS)
    absorbing: bool = setting(True, "A terminal step is worth the value of an absorbing state kept forever "
                                     "(gamma / (1 - gamma) times its reward): the rollout's lowest reward where "
                                     "episodes end in failure (a fall), its highest where they end in success (a "
                                     "goal), so ending an episode is never free (Kostrikov et al. 2019's absorbing "
                                     "state; docs/reward-forms.md).")
    lr_anneal: bool = setting(True, "Decay the learning rates of the algorithm's own networks linearly to 0 over "
                                    "the run, on PPO's lr-anneal schedule: the reward stops moving when the "
                                    "learner does.")

    def __post_init__(self) -> None:
        check(self)


def action_inputs(act_space: gym.Space) -> tuple[int, int | None]:
    """``(act_dim, n_actions)`` for :class:`ailo.rewards.Discriminator`: n_actions is set for discrete spaces."""
    if isinstance(act_space, gym.spaces.Discrete):
        return 1, int(act_space.n)
    return int(act_space.shape[0]), None


def disc_metrics(st: DiscStats, real: str = "expert", prefix: str = "disc") -> dict:
    """The BCE part of the loss, the accuracy on each class and the R1 penalty, as plain floats."""
    return {f"{prefix}_loss": float(st.loss), f"{prefix}_acc_{real}": float(st.acc_real),
            f"{prefix}_acc_learner": float(st.acc_fake), f"{prefix}_grad_penalty": float(st.grad_penalty)}


class Adversarial(Algorithm):
    """Base of the discriminator-based methods; see the module docstring."""

    Params = DiscParams

    def __init__(self, ctx: Context, params: DiscParams):
        super().__init__(ctx, params)
        self.demos = ctx.demos
        self.norm = ctx.demos.state_normalizer()
        self.obs_dim = ctx.obs_space.shape[0]
        self.act_dim, self.n_actions = action_inputs(ctx.act_space)
        self.build()

    def build(self) -> None:
        """Create the method's nets, optimizers and fixed expert inputs."""
        raise NotImplementedError

    # -- shared pieces --------------------------------------------------------------------------
    def discriminator(self, use_state: bool = True, use_action: bool = False, use_next_state: bool = False,
                      hidden=None, out_dim: int = 1, norm=None) -> Discriminator:
        """A net of the shared family on the chosen inputs, states through the demos' normalizer (or
        ``norm``: anything with a ``normalize(x)``)."""
        return Discriminator(self.obs_dim, self.act_dim, norm or self.norm, use_state=use_state, use_action=use_action,
                             use_next_state=use_next_state, hidden=hidden or self.p.disc_hidden,
                             n_actions=self.n_actions if use_action else None, out_dim=out_dim)

    def expert_states(self) -> np.ndarray:
        """Every state of the demonstrations: their ``s`` and their ``s'``."""
        return np.concatenate([self.demos.observations, self.demos.next_observations]).astype(np.float64)

    def fit(self, net: torch.nn.Module, opt: torch.optim.Optimizer, x_real: torch.Tensor, x_fake: torch.Tensor,
            **kw) -> DiscStats:
        """One iteration's training of ``net`` (real = 1, fake = 0) with the family's settings."""
        p = self.p
        return train_classifier(net, opt, x_real, x_fake, p.disc_updates, p.disc_batch, p.gp_coef, self.ctx.rng, **kw)

    def reward_from(self, logit: np.ndarray, batch: Batch) -> np.ndarray:
        """``reward_form(logit)`` in the batch's ``(T, N)`` layout; with ``absorbing``, each terminal
        step also gets ``gamma / (1 - gamma) * r_a``: the discounted value of staying forever in an
        absorbing state. Where episodes end in failure no expert visits it, and ``r_a`` is the
        rollout's worst reward; where they end in success the expert's episodes end there too, and
        ``r_a`` is its best."""
        r = reward_from_logits(torch.as_tensor(logit), self.p.reward_form).numpy()
        r = r.reshape(batch.n_steps, batch.n_envs).astype(np.float64)
        if self.p.absorbing and batch.terminated.any():
            gamma = self.ctx.gamma
            success = self.ctx.task is not None and self.ctx.task.ends_on == "success"
            r_a = float(r.max() if success else r.min())
            r = r + batch.terminated * (gamma / (1.0 - gamma) * r_a)
        return r


__all__ = ["Adversarial", "DiscParams", "action_inputs", "disc_metrics"]
