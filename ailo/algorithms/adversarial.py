"""What the adversarial baselines (``gaifo``, ``vail``, ``i2l``) share beyond :mod:`ailo.rewards`.

* :class:`DiscParams`: the reward-net family's hyperparameters (SPEC section 3), with the same
  defaults as :class:`ailo.algorithms.ailo.AILOParams`, so a comparison differs only in the algorithm.
* :func:`action_inputs`: how a ``(s, a)`` discriminator sees this task's actions (one-hot for the
  grid world's discrete actions, the raw vector otherwise).
* :func:`batch_reward`: a discriminator's logits on a batch turned into the learner's ``(T, N)`` reward.
* :func:`disc_metrics`: the metric columns of one :func:`ailo.rewards.train_classifier` call.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from ailo.errors import AiloError
from ailo.rewards import REWARD_FORMS, DiscStats, reward_from_logits
from ailo.rollout import Batch


@dataclass
class DiscParams:
    """The discriminator / reward network of SPEC section 3 (defaults as in AILOParams)."""

    disc_lr: float = 1e-4
    """Adam learning rate of the discriminator."""
    disc_updates: int = 5
    """Discriminator gradient steps per iteration."""
    disc_batch: int = 128
    """Rows of each class (real, fake) per discriminator minibatch, drawn with replacement."""
    disc_hidden: tuple = (128, 128, 128)
    """Hidden layers of the discriminator MLP (tanh)."""
    gp_coef: float = 10.0
    """Weight of the R1 gradient penalty on the real samples (as gp_coef / 2 * E||grad||^2)."""
    reward_form: str = "gail"
    """Learner reward from the discriminator's logit: gail (softplus), airl (logit) or logd."""
    lr_anneal: bool = False
    """Decay the learning rates of the algorithm's own networks (discriminators, AILO's advisor,
    I2L's critic) linearly to 0 over the run, on the schedule of PPO's ``lr_anneal``: the reward
    stops moving when the learner does."""

    def check(self) -> None:
        if self.reward_form not in REWARD_FORMS:
            raise AiloError(f"unknown reward-form {self.reward_form!r}: use one of {', '.join(REWARD_FORMS)}")
        for name in ("disc_updates", "disc_batch"):
            if getattr(self, name) < 1:
                raise AiloError(f"{name.replace('_', '-')} must be at least 1, not {getattr(self, name)}")


def action_inputs(act_space: gym.Space) -> tuple[int, int | None]:
    """``(act_dim, n_actions)`` for :class:`ailo.rewards.Discriminator`: n_actions is set for discrete spaces."""
    if isinstance(act_space, gym.spaces.Discrete):
        return 1, int(act_space.n)
    return int(act_space.shape[0]), None


def batch_reward(logit: np.ndarray, form: str, batch: Batch) -> np.ndarray:
    """``reward_form(logit)`` reshaped to the batch's ``(T, N)`` layout."""
    r = reward_from_logits(torch.as_tensor(logit), form).numpy()
    return r.reshape(batch.n_steps, batch.n_envs)


def disc_metrics(st: DiscStats, real: str = "expert") -> dict:
    """``disc_loss`` (the BCE part), accuracy on each class and the R1 penalty, as plain floats."""
    return {"disc_loss": float(st.loss), f"disc_acc_{real}": float(st.acc_real),
            "disc_acc_learner": float(st.acc_fake), "disc_grad_penalty": float(st.grad_penalty)}


__all__ = ["DiscParams", "action_inputs", "batch_reward", "disc_metrics"]
