"""AILO: Advisor-augmented Imitation Learning from Observations (Gangwani, Zhou, Peng; ICLR 2022).

Algorithm 1 of the paper, with every component of SPEC section 4. Per iteration, after the shared
loop has rolled out the learner ``pi`` in the l-MDP (``tau``):

1. :meth:`AILO.update_models`, step 2: the state classifier ``D'(s)``, expert states (label 1) vs
   learner states (label 0); ``rho_e(s) / rho_pi(s) ~= D'/(1-D') = exp(logit)`` (Appendix A.1).
2. :meth:`AILO.update_models`, step 3 (Eq. 1): the reward network ``f_omega(s, a)`` separates
   advisor pairs ``(s_e, a ~ pi~(.|s_e))`` (real) from learner pairs ``(s, a)`` of ``tau`` (fake).
   Eq. 1's Lagrangian ``E_adv[f] - E_pi[f]`` is unbounded in ``f``; as in GAIL we use its
   classifier form with the R1 gradient penalty, so the learner's reward is *high on pairs that
   look like the advisor's* (the sign SPEC asks for).
3. :meth:`AILO.reward` (step 4): ``r_t = reward_form(f_omega(s_t, a_t))``; MaxEnt PPO then
   optimizes ``r_t - alpha log pi(a_t|s_t)`` (the shared :class:`ailo.ppo.MaxEntPPO`).
4. :meth:`AILO.after_policy` (step 5, Eq. 5): the advisor's importance-sampled score-function
   gradient ``E_tau[ w(s,a) r_RED(s,s') grad log pi~(a|s) ]`` with
   ``w = D'(s)/(1-D'(s)) * pi~(a|s)/pi(a|s)`` (:func:`advisor_surrogate`).

Importance weights (SPEC: "say which"): by default *self-normalized* (they sum to 1), after
truncating each raw weight at ``median * is_clip``: with 100 expert states the state classifier's
ratio spans many orders of magnitude, and truncation at a multiple of the *mean* still lets one
weight take the whole batch. ``is_weights=clipped`` (raw weights capped at ``is_clip``, averaged
over n) and ``plain`` (unbiased, unbounded variance) are the alternatives. The effective sample
size ``(sum w)^2 / sum w^2`` is logged as a fraction of n. Weights are never raised: an earlier
version also clipped them from below at ``median / is_clip``, which gave samples the advisor would
never draw a tenth of a typical weight -- and their score ``d log pi~ / d theta`` is huge -- so
they steered the advisor.

Baseline (SPEC: "subtract a baseline"): available as ``baseline=True`` (the self-normalized
estimate of ``E[r_RED]``), off by default. On-policy, ``E[b grad log pi~] = 0``; with
self-normalized weights on the learner's samples, ``sum_i c_i grad log pi~(a_i|s_i)`` is the
gradient of the weighted log-likelihood of those samples, so subtracting ``b`` pushes the advisor
away from every sample by ``b`` at every step, and a Gaussian advisor's std shrinks from both
sides. On Hopper that drove its log-std to the floor and its mean off the learner's actions
(``is_log_w_mean`` -3e5 within 300k steps). Without the baseline every term pulls toward a
learner action, weighted by ``c_i * r_RED(s_i, s'_i)``: an importance-weighted, RED-weighted
regression onto the learner's best transitions, which stays inside the data.

Action space of the ratio and of the score function (``is_actions``): the env clips actions to its
bounds, so the transitions -- all Eq. 5 rewards -- depend only on the applied action
``clip(a)``. By default both ``pi~`` and ``pi`` are scored as distributions over the applied action
(the clipped Gaussian: tail mass at a bound, density inside). With the raw Gaussian densities
instead, nothing holds the advisor's mean inside the bounds (past them every action has the same
effect): it drifted to |mean| ~ 130 on Hopper with the log-std at its floor, the log-ratios of the
learner's samples reached -1e6, the weights carried no information (ESS pinned at the 0.51 that
a half-high, half-low clip gives) and the advisor acted bang-bang (closed-loop return ~0.01).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ailo.algorithms.adversarial import DiscParams, action_inputs, batch_reward
from ailo.algorithms.base import Algorithm, Context
from ailo.errors import AiloError
from ailo.nets import CategoricalPolicy, GaussianPolicy, make_policy
from ailo.rewards import Discriminator, make_optimizer, train_classifier
from ailo.rollout import Batch

IS_MODES = ("self-normalized", "clipped", "plain")
IS_ACTIONS = ("applied", "raw")


@dataclass
class AILOParams(DiscParams):
    """Hyperparameters of AILO. The ``disc_*``, ``gp_coef`` and ``reward_form`` fields (the shared
    reward-net family, SPEC section 3) apply to both f_omega and D'."""

    advisor_lr: float = 1e-4
    advisor_updates: int = 5
    """Full-batch Adam steps of the advisor per iteration (weights recomputed each step)."""
    advisor_hidden: tuple = (64, 64)
    advisor_log_std_min: float = -2.5
    """Floor of the advisor's log-std, so its importance weights keep overlapping the learner's."""
    advisor_entropy: float = 0.0
    """Weight of the advisor's entropy on the expert states, added to Eq. 5's objective. Keeps a
    softmax advisor from locking onto a move before the score-function gradient has seen the
    alternatives (the paper's draft notes the objective may need this term); 0 = Eq. 5 alone."""
    advisor_actions: int = 4
    """Advisor actions sampled per expert state for f_omega's real set."""
    is_weights: str = "self-normalized"
    """self-normalized | clipped | plain (see the module docstring)."""
    is_clip: float = 10.0
    """Truncation of raw importance weights: at median * is_clip when self-normalized; at is_clip
    (absolute) when clipped."""
    baseline: bool = False
    """Subtract the weighted mean RED score from the advisor's reward. Off by default: with
    self-normalized weights of off-policy samples, ``-b * sum_i c_i grad log pi~(a_i|s_i)`` is not
    zero in expectation but ``b`` times a push *away* from the weighted samples (see the module
    docstring); without it the update pulls the advisor toward the learner's actions in proportion
    to ``c_i * r_RED`` and cannot run off."""
    is_actions: str = "applied"
    """applied | raw: the action space of Eq. 5's ratio ``pi~(a|s)/pi(a|s)`` and score function.
    ``applied`` (continuous actions) uses the likelihood of the action the env applies (the clipped
    Gaussian, :meth:`ailo.nets.GaussianPolicy.log_prob_applied`); ``raw`` the Gaussian density of the
    sampled action. See the module docstring."""


def importance_weights(log_w: torch.Tensor, mode: str, clip: float) -> tuple[torch.Tensor, float]:
    """Coefficients ``c_i`` such that the estimate of ``E_target[g]`` is ``sum_i c_i g_i``; and the ESS fraction."""
    n = log_w.shape[0]
    if mode == "plain":
        w = log_w.exp()
        c = w / n
    elif mode == "clipped":
        w = log_w.exp().clamp(max=clip)
        c = w / n
    elif mode == "self-normalized":
        med = log_w.median()
        bound = float(np.log(clip))
        w = (log_w.clamp(max=med + bound) - med).exp()
        c = w / w.sum()
    else:
        raise AiloError(f"unknown is-weights {mode!r}: use one of {', '.join(IS_MODES)}")
    ess = float(w.sum() ** 2 / (w.pow(2).sum() + 1e-300)) / n
    return c, ess


def advisor_surrogate(logp_adv: torch.Tensor, logp_beh: torch.Tensor, log_state_ratio: torch.Tensor,
                      reward: torch.Tensor, mode: str = "self-normalized", clip: float = 10.0,
                      baseline: bool = True) -> tuple[torch.Tensor, dict]:
    """Loss whose gradient is minus Eq. 5's IS estimate of ``grad E_{rho_e, pi~}[r_RED]``.

    ``log w = log_state_ratio + logp_adv - logp_beh`` (weights are held constant in the gradient:
    the score-function estimator differentiates only ``log pi~(a|s)``).
    """
    with torch.no_grad():
        log_w = log_state_ratio + logp_adv.detach() - logp_beh
        c, ess = importance_weights(log_w, mode, clip)
        objective = float((c * reward).sum())
        b = (c * reward).sum() / c.sum() if baseline else torch.zeros(())
    loss = -(c * (reward - b) * logp_adv).sum()
    return loss, {"is_ess": ess, "is_w_max": float(c.max() / c.sum()) if c.sum() > 0 else 0.0,
                  "advisor_objective": objective, "is_log_w_mean": float(log_w.mean())}


class AILO(Algorithm):
    name = "ailo"
    needs_red = True
    Params = AILOParams

    def __init__(self, ctx: Context, params: AILOParams):
        super().__init__(ctx, params)
        params.check()
        if params.is_weights not in IS_MODES:
            raise AiloError(f"unknown is-weights {params.is_weights!r}: use one of {', '.join(IS_MODES)}")
        if params.is_actions not in IS_ACTIONS:
            raise AiloError(f"unknown is-actions {params.is_actions!r}: use one of {', '.join(IS_ACTIONS)}")
        demos, p = ctx.demos, params
        self.norm = demos.state_normalizer()
        obs_dim = ctx.obs_space.shape[0]
        self.advisor = make_policy(ctx.obs_space, ctx.act_space, p.advisor_hidden)
        self.advisor_opt = torch.optim.Adam(self.advisor.parameters(), lr=p.advisor_lr)
        self.discrete = isinstance(self.advisor, CategoricalPolicy)
        act_dim, n_actions = action_inputs(ctx.act_space)
        self.f = Discriminator(obs_dim, act_dim, self.norm, use_state=True, use_action=True,
                               hidden=p.disc_hidden, n_actions=n_actions)
        self.f_opt = make_optimizer(self.f, p.disc_lr)
        # f_omega sees the action the env applies (clipped to its bounds), for advisor and learner
        # alike: out-of-range magnitudes are not physics, only a cue to tell the two apart
        self.act_low = None if self.discrete else ctx.act_space.low.astype(np.float64)
        self.act_high = None if self.discrete else ctx.act_space.high.astype(np.float64)
        # bounds of Eq. 5's likelihoods (None: the raw densities)
        self.is_bounds = ((None, None) if self.discrete or p.is_actions == "raw" else
                          (torch.as_tensor(self.act_low, dtype=torch.float32),
                           torch.as_tensor(self.act_high, dtype=torch.float32)))
        self._logp_beh = None   # the behaviour policy's log-likelihoods of this iteration's batch
        self.d_state = Discriminator(obs_dim, act_dim, self.norm, use_state=True, hidden=p.disc_hidden)
        self.d_state_opt = make_optimizer(self.d_state, p.disc_lr)
        self.expert_states = np.concatenate([demos.observations, demos.next_observations]).astype(np.float64)
        self.x_expert_states = self.d_state.features(self.expert_states)      # D' real class: fixed
        self.red = ctx.red
        if self.red.obs_dim != obs_dim:
            raise AiloError(f"RED was trained on obs_dim {self.red.obs_dim}, the task has {obs_dim}: "
                            f"pretrain RED on demonstrations of this task")

    # -- steps 2 and 3 --------------------------------------------------------------------------
    def applied(self, a: np.ndarray) -> np.ndarray:
        return a if self.discrete else np.clip(a, self.act_low, self.act_high)

    def advisor_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(s_e, a ~ pi~(.|s_e))``, ``advisor_actions`` samples per expert state."""
        s = np.repeat(self.expert_states, self.p.advisor_actions, axis=0)
        a, _ = self.advisor.act_np(self.norm.normalize(s), self.ctx.rng)
        return s, self.applied(a.reshape(len(s), -1))

    def behaviour_log_prob(self, batch: Batch) -> torch.Tensor:
        """log pi(a|s) of the batch under the policy that collected it, in Eq. 5's action space.

        Must run before the learner's update (it is, from :meth:`update_models`): the learner and
        its observation normalizer are then still the ones that sampled the batch.
        """
        if self.is_bounds[0] is None:
            return torch.as_tensor(batch.flat("logp"), dtype=torch.float32)
        ppo = self.ctx.ppo
        with torch.no_grad():
            obs = torch.as_tensor(ppo.normalize(batch.flat("obs")), dtype=torch.float32)
            act = torch.as_tensor(batch.flat("act"), dtype=torch.float32)
            return ppo.policy.log_prob_applied(obs, act, *self.is_bounds)

    def update_models(self, batch: Batch) -> dict:
        p, rng = self.p, self.ctx.rng
        self._logp_beh = (batch, self.behaviour_log_prob(batch))
        s, a = batch.flat("obs"), batch.flat("act")
        st = train_classifier(self.d_state, self.d_state_opt, self.x_expert_states, self.d_state.features(s),
                              p.disc_updates, p.disc_batch, p.gp_coef, rng)
        s_adv, a_adv = self.advisor_pairs()
        fs = train_classifier(self.f, self.f_opt, self.f.features(s_adv, a_adv), self.f.features(s, self.applied(a)),
                              p.disc_updates, p.disc_batch, p.gp_coef, rng)
        return {"d_state_loss": st.loss, "d_state_acc_expert": st.acc_real, "d_state_acc_learner": st.acc_fake,
                "f_loss": fs.loss, "f_acc_advisor": fs.acc_real, "f_acc_learner": fs.acc_fake,
                "f_grad_penalty": fs.grad_penalty}

    # -- step 4 ---------------------------------------------------------------------------------
    def reward(self, batch: Batch) -> np.ndarray:
        return batch_reward(self.f.logits(batch.flat("obs"), self.applied(batch.flat("act"))), self.p.reward_form,
                            batch)

    # -- step 5 ---------------------------------------------------------------------------------
    def after_policy(self, batch: Batch) -> dict:
        p = self.p
        s, a, s2 = batch.flat("obs"), batch.flat("act"), batch.flat("next_obs")
        r_red = torch.as_tensor(self.red.score(s, s2), dtype=torch.float32)
        log_ratio = torch.as_tensor(self.d_state.logits(s), dtype=torch.float32)
        if self._logp_beh is None or self._logp_beh[0] is not batch:
            raise AiloError("AILO.after_policy needs update_models on the same batch first (Algorithm 1's order)")
        logp_beh = self._logp_beh[1]
        self._logp_beh = None
        obs_t = torch.as_tensor(self.norm.normalize(s), dtype=torch.float32)
        act_t = torch.as_tensor(a, dtype=torch.float32)
        stats: dict = {}
        expert_t = (torch.as_tensor(self.norm.normalize(self.expert_states), dtype=torch.float32)
                    if p.advisor_entropy > 0 else None)
        for _ in range(p.advisor_updates):
            logp_adv = self.advisor.log_prob_applied(obs_t, act_t, *self.is_bounds)
            loss, stats = advisor_surrogate(logp_adv, logp_beh, log_ratio, r_red, p.is_weights, p.is_clip,
                                            p.baseline)
            if p.advisor_entropy > 0:
                loss = loss - p.advisor_entropy * self.advisor.mean_entropy(expert_t)
            self.advisor_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.advisor_opt.step()
            if isinstance(self.advisor, GaussianPolicy):
                with torch.no_grad():
                    self.advisor.log_std.clamp_(min=p.advisor_log_std_min)
        self.advisor.sync_numpy()
        out = {"red_learner": float(r_red.mean()), "red_learner_max": float(r_red.max()),
               "state_log_ratio_mean": float(log_ratio.mean()), "advisor_loss": float(loss.detach()), **stats}
        if isinstance(self.advisor, GaussianPolicy):
            out["advisor_log_std"] = float(self.advisor.log_std.detach().mean())
        return out

    def extra_policies(self) -> dict:
        return {"advisor": (self.advisor, self.norm)}

    def optimizers(self) -> list:
        return [(self.f_opt, self.p.disc_lr), (self.d_state_opt, self.p.disc_lr), (self.advisor_opt, self.p.advisor_lr)]

    # -- state ----------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"advisor": self.advisor.state_dict(), "advisor_opt": self.advisor_opt.state_dict(),
                "f": self.f.state_dict(), "f_opt": self.f_opt.state_dict(),
                "d_state": self.d_state.state_dict(), "d_state_opt": self.d_state_opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.advisor.load_state_dict(state["advisor"])
        self.advisor_opt.load_state_dict(state["advisor_opt"])
        self.f.load_state_dict(state["f"])
        self.f_opt.load_state_dict(state["f_opt"])
        self.d_state.load_state_dict(state["d_state"])
        self.d_state_opt.load_state_dict(state["d_state_opt"])
        self.advisor.sync_numpy()


__all__ = ["AILO", "AILOParams", "IS_ACTIONS", "advisor_surrogate", "importance_weights"]
