"""BCO(alpha): Behavioral Cloning from Observation (Torabi, Warnell, Stone; 2018a).

An inverse dynamics model ``g(s, s') -> a`` is learned from the learner's own interaction in the
l-MDP, labels the expert's transitions with the actions that would produce them, and the policy is
fit to those labels by behavioural cloning. Algorithm 1 of Torabi 2018a (BCO(alpha)), with each
iteration of the shared loop one round:

1. roll out ``pi`` in the l-MDP for one batch (the trainer: env steps are counted as for every
   other method). The first round's policy is the untrained Gaussian / uniform-ish softmax
   policy, i.e. the paper's pre-demonstration random exploration ``I^pre``; every later round is
   the paper's post-demonstration ``alpha |I^pre|`` steps with ``alpha`` = 1 (one batch per round;
   ``alpha`` is set by ``--steps``: rounds = steps / batch size);
2. :meth:`BCO.update_models`, model learning (Eq. B1): add the batch's ``(s, s', a)`` to the
   interaction buffer ``T^pi`` (all rounds so far, FIFO past ``buffer_capacity``), then
   ``inverse_updates`` Adam steps of ::

       (B1)  theta* = argmax_theta  sum_{(s, s', a) in T^pi} log p_theta(a | s, s')

   i.e. cross-entropy over the actions for discrete spaces (the grid world) and, for continuous
   ones, mean squared error on the action the env applied (clipped to the bounds): a Gaussian
   with fixed variance, whose mean is the inferred action;
3. :meth:`BCO.update_policy`, action inference and behavioural cloning (Eq. B2): label every expert
   transition with ``a~ = argmax_a p_theta(a | s_e, s_e')`` and take ``bc_updates`` Adam steps of ::

       (B2)  phi* = argmax_phi  sum_{(s_e, a~)} log pi_phi(a~ | s_e)

   on the learner itself (:meth:`ailo.ppo.MaxEntPPO.clone`; no PPO update: this method replaces the
   policy step). The policy acts on normalized observations, so the running observation normalizer
   is first updated with the batch's states (:meth:`ailo.ppo.MaxEntPPO.observe`, as PPO would) and
   the expert states go through it too.

:meth:`BCO.reward` returns zeros: BCO has no reward, and the trainer's reward is unused because
:meth:`BCO.update_policy` does not call PPO.

Choices: the inverse model sees ``(s, s')`` through the demonstrations' fixed normalizer (the states
it must label are the expert's; inputs do not drift between rounds) and is an MLP of the reward-net
family's shape. The Gaussian policy's log-std is floored at ``log_std_min`` after every BC step:
maximizing (B2) on a few dozen states would otherwise shrink it towards the clamp and leave the
later rounds without exploration, the data the inverse model learns from. Evaluation uses the
mean action, which the floor does not affect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ailo.algorithms.base import Algorithm, Context
from ailo.config import check, setting
from ailo.nets import RunningNorm, mlp
from ailo.rollout import Batch


@dataclass
class BCOParams:
    """Hyperparameters of BCO(alpha)."""

    inverse_hidden: tuple = setting((128, 128, 128), "Hidden layers of the inverse dynamics model g(s, s') (tanh).",
                                    min=1)
    inverse_lr: float = setting(1e-3, "Adam learning rate of the inverse model.", min=0.0)
    inverse_updates: int = setting(200, "Inverse-model gradient steps per round (Eq. B1).", min=1)
    inverse_batch: int = setting(256, "Transitions per inverse-model minibatch, drawn with replacement.", min=1)
    buffer_capacity: int = setting(200_000, "Most transitions the interaction buffer holds; the oldest go first.",
                                   min=1)
    bc_lr: float = setting(1e-3, "Adam learning rate of behavioural cloning.", min=0.0)
    bc_updates: int = setting(200, "Behavioural-cloning gradient steps per round (Eq. B2).", min=1)
    bc_batch: int = setting(256, "Expert transitions per BC minibatch, drawn with replacement.", min=1)
    log_std_min: float = setting(-1.0, "Floor of the Gaussian policy's log-std after each BC step (keeps later "
                                       "rounds exploring).", max=2.0)

    def __post_init__(self) -> None:
        check(self)


class InverseDynamics(nn.Module):
    """``g(s, s')``: action regressor (continuous) or logits over ``n_actions`` (discrete)."""

    def __init__(self, obs_dim: int, act_space: gym.Space, norm: RunningNorm, hidden: Sequence[int] = (128, 128, 128)):
        super().__init__()
        self.norm = norm
        self.discrete = isinstance(act_space, gym.spaces.Discrete)
        if self.discrete:
            self.out_dim = int(act_space.n)
        else:
            self.out_dim = int(act_space.shape[0])
            self.low = act_space.low.astype(np.float64)
            self.high = act_space.high.astype(np.float64)
        self.body = mlp(2 * obs_dim, self.out_dim, hidden)

    def features(self, s, s_next) -> torch.Tensor:
        x = np.concatenate([self.norm.normalize(np.asarray(s, np.float64)),
                            self.norm.normalize(np.asarray(s_next, np.float64))], axis=-1)
        return torch.as_tensor(x, dtype=torch.float32)

    def targets(self, act: np.ndarray) -> torch.Tensor:
        """What the model is fit to: the action index, or the action the env applied (clipped)."""
        act = np.asarray(act)
        if self.discrete:
            return torch.as_tensor(act.reshape(-1).astype(np.int64))
        return torch.as_tensor(np.clip(act.reshape(len(act), -1), self.low, self.high), dtype=torch.float32)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)

    def loss(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Negative log-likelihood of (B1): cross-entropy, or MSE (a fixed-variance Gaussian)."""
        out = self(x)
        if self.discrete:
            return F.cross_entropy(out, y)
        return (out - y).pow(2).mean()

    def error(self, x: torch.Tensor, y: torch.Tensor) -> float:
        """Misclassification rate (discrete) or mean squared action error (continuous)."""
        with torch.no_grad():
            out = self(x)
            if self.discrete:
                return float((out.argmax(-1) != y).float().mean())
            return float((out - y).pow(2).mean())

    def predict(self, s, s_next) -> np.ndarray:
        """The inferred actions, shaped as ``Batch.act`` stores them: ``(n, act_dim)``, ``(n, 1)`` if discrete."""
        with torch.no_grad():
            out = self(self.features(s, s_next)).double().numpy()
        if self.discrete:
            return out.argmax(-1).reshape(-1, 1).astype(np.float64)
        return np.clip(out, self.low, self.high)


class BCO(Algorithm):
    name = "bco"
    Params = BCOParams
    state = ("g", "g_opt", "buf_s", "buf_s2", "buf_a")

    def __init__(self, ctx: Context, params: BCOParams):
        super().__init__(ctx, params)
        demos = ctx.demos
        self.norm = demos.state_normalizer()
        obs_dim = ctx.obs_space.shape[0]
        self.g = InverseDynamics(obs_dim, ctx.act_space, self.norm, params.inverse_hidden)
        self.g_opt = torch.optim.Adam(self.g.parameters(), lr=params.inverse_lr)
        self.expert_s = np.asarray(demos.observations, np.float64)
        self.expert_s2 = np.asarray(demos.next_observations, np.float64)
        act_width = 1 if self.g.discrete else self.g.out_dim
        self.buf_s = np.zeros((0, obs_dim))
        self.buf_s2 = np.zeros((0, obs_dim))
        self.buf_a = np.zeros((0, act_width))

    # -- step 2: Eq. B1 -------------------------------------------------------------------------
    def add(self, s: np.ndarray, s_next: np.ndarray, a: np.ndarray) -> None:
        """Append transitions to the interaction buffer, keeping the newest ``buffer_capacity``."""
        cap = self.p.buffer_capacity
        self.buf_s = np.concatenate([self.buf_s, s])[-cap:]
        self.buf_s2 = np.concatenate([self.buf_s2, s_next])[-cap:]
        self.buf_a = np.concatenate([self.buf_a, a.reshape(len(a), -1)])[-cap:]

    def fit_inverse(self) -> float:
        """``inverse_updates`` Adam steps of (B1) on minibatches of the buffer; returns the mean loss."""
        p, rng = self.p, self.ctx.rng
        x, y = self.g.features(self.buf_s, self.buf_s2), self.g.targets(self.buf_a)
        total = 0.0
        for _ in range(p.inverse_updates):
            idx = torch.as_tensor(rng.integers(0, len(x), p.inverse_batch))
            loss = self.g.loss(x[idx], y[idx])
            self.g_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.g_opt.step()
            total += float(loss.detach())
        return total / p.inverse_updates

    def update_models(self, batch: Batch) -> dict:
        s, s2, a = batch.flat("obs"), batch.flat("next_obs"), batch.flat("act")
        fresh = self.g.error(self.g.features(s, s2), self.g.targets(a))
        self.add(s, s2, a)
        loss = self.fit_inverse()
        after = self.g.error(self.g.features(s, s2), self.g.targets(a))
        return {"inverse_loss": loss, "inverse_error_fresh": fresh, "inverse_error_fit": after,
                "buffer_transitions": len(self.buf_s)}

    def reward(self, batch: Batch) -> np.ndarray:
        return np.zeros((batch.n_steps, batch.n_envs))

    # -- step 3: Eq. B2 -------------------------------------------------------------------------
    def infer_expert_actions(self) -> np.ndarray:
        return self.g.predict(self.expert_s, self.expert_s2)

    def update_policy(self, batch: Batch, reward: np.ndarray) -> dict:
        p, ppo = self.p, self.ctx.ppo
        ppo.observe(batch.flat("obs"))
        a_e = self.infer_expert_actions()
        out = {"bc_nll": ppo.clone(self.expert_s, a_e, p.bc_updates, p.bc_batch, p.bc_lr, self.ctx.rng, p.log_std_min)}
        if self.g.discrete:
            counts = np.bincount(a_e.reshape(-1).astype(np.int64), minlength=self.g.out_dim)
            out["inferred_action_mode_frac"] = float(counts.max() / counts.sum())
        else:
            out["inferred_action_std"] = float(a_e.std(0).mean())
            out["policy_log_std"] = ppo.log_std
        return out

__all__ = ["BCO", "BCOParams", "InverseDynamics"]
