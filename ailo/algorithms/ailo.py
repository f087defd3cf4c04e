"""AILO: Advisor-augmented Imitation Learning from Observations (Gangwani, Zhou, Peng; ICLR 2022).

Algorithm 1 of the paper. Per iteration, after the shared loop has rolled out the learner ``pi``
in the l-MDP (``tau``):

1. :meth:`AILO.update_models`, step 2: the state classifier ``D'(s)``, expert states (label 1) vs
   learner states (label 0); ``rho_e(s) / rho_pi(s) ~= D'/(1-D') = exp(logit)`` (Appendix A.1).
2. :meth:`AILO.update_models`, step 3 (Eq. 1): the reward network ``f_omega(s, a)`` separates
   advisor pairs ``(s_e, a ~ pi~(.|s_e))`` (real) from learner pairs ``(s, a)`` of ``tau`` (fake),
   as a classifier with the R1 penalty: the learner's reward is high on pairs like the advisor's.
   With ``advisor_contrast`` (default 0.5), that share of the fake rows is the learner's own
   actions at the expert states, ``(s_e, a ~ pi(.|s_e))``, which only the action tells apart.
   With ``f_form="split"`` (an option) f_omega is not trained and the learner's logit is Eq. 1's
   optimum in closed form, ``logit D'(s) + log pi~(a|s) - log pi(a|s)``.
3. :meth:`AILO.reward` (step 4): ``r_t = reward_form(f_omega(s_t, a_t))``, optimized by the shared
   MaxEnt PPO.
4. :meth:`AILO.after_policy` (step 5, Eq. 5): the advisor's importance-sampled score-function
   gradient ``E_tau[ w(s,a) (r_RED(s,s') - b) grad log pi~(a|s) ]`` with
   ``w = D'(s)/(1-D'(s)) * pi~(a|s)/pi(a|s)`` over the applied action, self-normalized and
   truncated from above, and ``b`` the weighted mean of r_RED (:func:`advisor_surrogate`). The
   default estimator is advantage-weighted regression (:func:`advisor_awr_loss`); ``model``
   optimizes Eq. 4 through a dynamics model fit to the learner's transitions, and ``reset`` (a
   privileged diagnostic) through the simulator put into the expert states. With ``advisor_gamma``
   > 0 (an option beyond the paper) awr and pg score each learner action by its GAE advantage of
   r_RED along the learner's trajectory instead of its own transition's r_RED.

docs/algorithms/ailo.md gives each equation's function, the choices the paper leaves open and why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ailo.algorithms.adversarial import Adversarial, DiscParams, disc_metrics
from ailo.config import setting
from ailo.dynamics import DynamicsModel
from ailo.errors import AiloError
from ailo.nets import RunningNorm, ValueNet, fit_regression, make_policy
from ailo.tasks import set_state_from_obs
from ailo.rollout import Batch, gae

IS_MODES = ("self-normalized", "clipped", "plain")
ADVANTAGES = ("centered", "standardized", "none")
ADVISOR_UPDATES = ("awr", "pg", "reset", "model")
ADVISOR_REWARDS = ("red", "constant")
F_FORMS = ("net", "split")

# what each mode-specific setting needs to be read (``only`` of ailo.config.setting): set otherwise, it is refused
_NET = (lambda p: p.f_form == "net", "f-form=net")
_MODEL = (lambda p: p.advisor_update == "model", "advisor-update=model")
_BC = (lambda p: p.advisor_bc > 0, "advisor-bc > 0")
_AWR = (lambda p: p.advisor_update == "awr", "advisor-update=awr")
_ROLLOUT = (lambda p: p.advisor_update in ("awr", "pg"), "advisor-update=awr or pg")
_SCORED = (lambda p: p.advisor_update != "awr", "advisor-update=pg, model or reset")
_CLIPPED = (lambda p: p.advisor_update in ("awr", "pg") and p.is_weights != "plain",
            "advisor-update=awr or pg with is-weights=self-normalized or clipped")
_MULTI_STEP = (lambda p: p.advisor_gamma > 0, "advisor-gamma > 0")        # itself only with awr or pg


@dataclass
class AILOParams(DiscParams):
    """Hyperparameters of AILO. The ``disc_*``, ``gp_coef`` and ``reward_form`` fields (the shared
    reward-net family) apply to both f_omega and D'."""

    advisor_lr: float = setting(1e-3, "Adam learning rate of the advisor (0 freezes it at its initialisation: an "
                                      "ablation).", min=0.0)
    advisor_updates: int = setting(5, "Full-batch Adam steps of the advisor per iteration.", min=1)
    advisor_hidden: tuple = setting((64, 64), "Hidden layers of the advisor (tanh).", min=1)
    advisor_log_std_min: float = setting(-2.5, "Floor of the advisor's log-std.", max=2.0)
    advisor_entropy: float = setting(0.0, "Weight of the advisor's entropy on the expert states, added to its "
                                          "objective (0: Eq. 4 alone).", min=0.0)
    advisor_actions: int = setting(4, "Advisor actions sampled per expert state for f_omega's real set (and, with "
                                      "advisor-update=model or reset, per expert state in the advisor's update).",
                                   min=1)
    advisor_contrast: float = setting(0.5, "Share of f_omega's fake rows that are the learner's own actions at the "
                                           "expert states, (s_e, a ~ pi(.|s_e)), beside its rollout pairs (0: Eq. 1 "
                                           "alone). They make f_omega tell the advisor's actions from the learner's at "
                                           "the same states; the saddle point is unchanged (docs/algorithms/ailo.md).",
                                      min=0.0, max=0.9, before=0.0, only=_NET)
    f_action_gp: float = setting(1.0, "Weight of f_omega's R1 penalty on its action inputs, relative to its state "
                                      "inputs (1: gp-coef on every input; 0: no penalty on the action, so f_omega may "
                                      "be as steep in the action as the advisor's samples make it).", min=0.0,
                                 before=1.0, only=_NET)
    f_form: str = setting("net", "net | split: the learner's reward logit. net is Eq. 1's reward net f_omega; split is "
                                 "Eq. 1's optimal logit in closed form, log rho_e/rho_pi(s) + log pi~(a|s) - log "
                                 "pi(a|s), from the state classifier D' and the two policies' likelihoods of the "
                                 "applied action, so every action-dependent part of the reward is the advice "
                                 "(docs/algorithms/ailo.md).", choices=F_FORMS, before="net")
    advisor_reward: str = setting("red", "red | constant: the advisor's reward; constant (1 everywhere) is an "
                                         "ablation that leaves only the imitation of the learner's own actions.",
                                  choices=ADVISOR_REWARDS)
    advisor_update: str = setting("awr", "awr | pg | model | reset: awr maximizes Eq. 4 with a KL penalty toward "
                                         "the learner, E[r_RED] - beta KL(pi~ || pi), by advantage-weighted "
                                         "regression onto the learner's actions; pg is Eq. 5's importance-sampled "
                                         "policy gradient; model maximizes Eq. 4 itself through a one-step dynamics "
                                         "model fit to the learner's transitions, scoring advisor-actions samples "
                                         "of the advisor at each expert state; reset does the same with the l-MDP "
                                         "simulator put into the expert states (a privileged diagnostic: the "
                                         "paper's setting allows no resets).",
                                  choices=ADVISOR_UPDATES)
    model_hidden: tuple = setting((128, 128), "Hidden layers of the dynamics model (tanh).", min=1,
                                  before=(128, 128), only=_MODEL)
    model_lr: float = setting(1e-3, "Adam learning rate of the dynamics model.", min=0.0, before=1e-3,
                              only=_MODEL)
    model_epochs: int = setting(5, "Passes over each rollout's transitions per iteration.", min=1,
                                before=5, only=_MODEL)
    advisor_bc: int = setting(0, "A diagnostic, not the paper's method: Adam steps per iteration that clone the "
                                 "advisor's mean action at the expert states, with the learner's own noise, into "
                                 "the learner (PPO's behavioural cloning, full batch, not annealed), so that the "
                                 "learner does take the advice there (0: off).", min=0, before=0)
    advisor_bc_lr: float = setting(3e-4, "The learning rate of advisor-bc's cloning steps.", min=0.0,
                                   min_exclusive=True, before=3e-4, only=_BC)
    advisor_temperature: float = setting(3.0, "beta of awr, in units of the weighted std of r_RED over the rollout "
                                              "(3 since results/hopper_advisor_temp; 1 before).",
                                         min=0.0, min_exclusive=True, only=_AWR)
    advisor_gamma: float = setting(0.0, "awr and pg: discount of r_RED in the score of each learner action the advisor "
                                        "learns from. 0 is Eq. 4 (one step: the transition's r_RED); above 0 the "
                                        "score is the GAE advantage of r_RED along the learner's trajectory, with a "
                                        "critic of r_RED under the learner, so an action is advised for the expert-"
                                        "like transitions it leads to, not only its own (beyond the paper; "
                                        "docs/algorithms/ailo.md). model and reset score one step by "
                                        "construction and do not read it.", min=0.0, max=0.999, before=0.0,
                                  only=_ROLLOUT)
    advisor_lambda: float = setting(0.95, "GAE lambda of the advisor's advantage.", min=0.0,
                                    max=1.0, before=0.95, only=_MULTI_STEP)
    advisor_advantage: str = setting("centered", "pg, model and reset: what multiplies grad log pi~: centered (r_RED "
                                                 "minus its weighted mean, or its state's mean with model and reset), "
                                                 "standardized (also divided by its std) or none.",
                                     choices=ADVANTAGES, only=_SCORED)
    is_weights: str = setting("self-normalized", "Importance weights: self-normalized, clipped or plain.",
                              choices=IS_MODES, only=_ROLLOUT)
    is_clip: float = setting(10.0, "Truncation of the weights: at median x is-clip when self-normalized, at is-clip "
                                   "when clipped.", min=1.0, only=_CLIPPED)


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
                      advantage: str = "centered") -> tuple[torch.Tensor, dict]:
    """Loss whose gradient is minus Eq. 5's IS estimate of ``grad E_{rho_e, pi~}[r_RED]``.

    ``log w = log_state_ratio + logp_adv - logp_beh``; the weights are held constant in the gradient
    (the score-function estimator differentiates only ``log pi~(a|s)``). ``advantage`` is what
    multiplies the score: the reward, the reward minus its weighted mean, or that divided by the
    weighted std.
    """
    with torch.no_grad():
        log_w = log_state_ratio + logp_adv.detach() - logp_beh
        c, ess = importance_weights(log_w, mode, clip)
        total = c.sum()
        objective = float((c * reward).sum())
        if advantage == "none" or total <= 0:
            adv = reward
        else:
            b = (c * reward).sum() / total
            adv = reward - b
            if advantage == "standardized":
                adv = adv / ((c * adv.pow(2)).sum() / total).sqrt().clamp_min(1e-12)
    loss = -(c * adv * logp_adv).sum()
    return loss, {"is_ess": ess, "is_w_max": float(c.max() / total) if total > 0 else 0.0,
                  "advisor_objective": objective, "is_log_w_mean": float(log_w.mean())}


def advisor_awr_loss(logp_adv: torch.Tensor, log_state_ratio: torch.Tensor, reward: torch.Tensor,
                     temperature: float = 1.0, mode: str = "self-normalized", clip: float = 10.0
                     ) -> tuple[torch.Tensor, dict]:
    """Negative weighted log-likelihood of the learner's actions, the weights
    ``rho_e/rho_pi(s) * exp((r - b) / (temperature * sigma))`` normalized by :func:`importance_weights`
    (``b``, ``sigma``: the mean and std of ``r`` under the state weights alone)."""
    with torch.no_grad():
        c_s, _ = importance_weights(log_state_ratio, mode, clip)
        total = c_s.sum()
        b = (c_s * reward).sum() / total
        sigma = ((c_s * (reward - b).pow(2)).sum() / total).sqrt().clamp_min(1e-12)
        c, ess = importance_weights(log_state_ratio + (reward - b) / (temperature * sigma), mode, clip)
    loss = -(c * logp_adv).sum()
    return loss, {"is_ess": ess, "is_w_max": float(c.max() / c.sum()), "advisor_objective": float(b)}


class AILO(Adversarial):
    name = "ailo"
    Params = AILOParams
    requires = ("demos", "red")
    state = ("advisor", "advisor_opt", "f", "f_opt", "d_state", "d_state_opt")
    scores_episodes = True

    def build(self) -> None:
        p, ctx = self.p, self.ctx
        # model and reset score one step from the expert states by construction: advisor-gamma > 0 is refused
        # there (its ``only``), so it means awr or pg scored along the learner's trajectory
        self.multi_step = p.advisor_gamma > 0
        if p.advisor_update == "reset":
            task = ctx.task
            if task is None or task.obs_qpos_skip is None or ctx.make_env is None:
                raise AiloError(f"advisor-update=reset puts the simulator into expert states, which task "
                                f"{getattr(task, 'name', None)!r} does not allow: use advisor-update=awr")
        if p.advisor_update in ("reset", "model"):
            if p.advisor_reward != "red":
                raise AiloError(f"advisor-update={p.advisor_update} with a constant advisor reward leaves nothing to "
                                f"compare, so the advisor would not move: use advisor-lr=0 for a frozen advisor")
            if p.advisor_actions < 2 and p.advisor_advantage != "none":
                raise AiloError(f"advisor-update={p.advisor_update} compares the advisor's actions at each expert "
                                f"state, so it needs advisor-actions >= 2: pass --param ailo.advisor-actions=4")
        if p.advisor_bc > 0 and self.n_actions is not None:
            raise AiloError("advisor-bc moves the learner's mean action onto the advisor's, which needs a "
                            "continuous action space: use advisor-bc=0 on this task")
        self.advisor = make_policy(ctx.obs_space, ctx.act_space, p.advisor_hidden, ctx.policy_kind)
        self.advisor_opt = self.adam(self.advisor, p.advisor_lr)
        # f_omega sees the action the env applies, for advisor and learner alike
        self.f = self.discriminator(use_action=True)
        self.f_opt = self.adam(self.f, p.disc_lr)
        self.f_gp_weights = None if p.f_action_gp == 1.0 else self.f.input_weights(action=p.f_action_gp)
        self.d_state = self.discriminator()
        self.d_state_opt = self.adam(self.d_state, p.disc_lr)
        self.expert_s = self.expert_states()
        self.x_expert_states = self.d_state.features(self.expert_s)      # D' real class: fixed
        self.expert_t = torch.as_tensor(self.norm.normalize(self.expert_s), dtype=torch.float32)
        self.red = ctx.red
        if self.red.obs_dim != self.obs_dim:
            raise AiloError(f"RED was trained on obs_dim {self.red.obs_dim}, the task has {self.obs_dim}: "
                            f"pretrain RED on demonstrations of this task")
        if p.advisor_update == "model":
            self.dyn = DynamicsModel(self.obs_dim, self.act_dim, self.norm, p.model_hidden)
            self.dyn_opt = self.adam(self.dyn, p.model_lr)
            self.state = AILO.state + ("dyn", "dyn_opt")
        if self.multi_step:
            # the learner's value of r_RED (in units of r_RED's running RMS), for the advisor's advantage
            self.red_value = ValueNet(self.obs_dim, p.advisor_hidden)
            self.red_value_opt = self.adam(self.red_value, 1e-3)
            self.red_scale = RunningNorm(1)
            self.state = self.state + ("red_value", "red_value_opt", "red_scale")

    # -- steps 2 and 3 --------------------------------------------------------------------------
    def expert_state_rows(self) -> np.ndarray:
        """Each expert state ``advisor_actions`` times in a row: the states of the advisor's samples."""
        return np.repeat(self.expert_s, self.p.advisor_actions, axis=0)

    def advisor_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(s_e, a ~ pi~(.|s_e))``, ``advisor_actions`` samples per expert state (applied actions)."""
        s = self.expert_state_rows()
        raw, _ = self.advisor.act_np(self.norm.normalize(s), self.ctx.rng)
        return s, self.advisor.applied_np(raw).reshape(len(s), -1)

    def contrast_pairs(self, n_rollout: int) -> tuple[np.ndarray, np.ndarray]:
        """``(s_e, a ~ pi(.|s_e))``: as many learner pairs at the expert states as make them an
        ``advisor_contrast`` share of f_omega's fake rows beside ``n_rollout`` rollout pairs."""
        k = self.p.advisor_contrast
        n = max(1, round(k / (1.0 - k) * n_rollout))
        s = self.expert_s[np.arange(n) % len(self.expert_s)]
        return s, np.asarray(self.ctx.ppo.sample_action(s, self.ctx.rng)).reshape(n, -1)

    def update_models(self, batch: Batch) -> dict:
        s, a = batch.flat("obs"), batch.flat("act")
        st = self.fit(self.d_state, self.d_state_opt, self.x_expert_states, self.d_state.features(s))
        if self.p.f_form == "split":
            return {**disc_metrics(st, prefix="d_state"), "f_advice": self.advice()}
        s_adv, a_adv = self.advisor_pairs()
        if self.p.advisor_contrast > 0:
            s_c, a_c = self.contrast_pairs(len(s))
            s, a = np.concatenate([s, s_c]), np.concatenate([a, a_c])
        fs = self.fit(self.f, self.f_opt, self.f.features(s_adv, a_adv), self.f.features(s, a),
                      gp_weights=self.f_gp_weights)
        return {**disc_metrics(st, prefix="d_state"), **disc_metrics(fs, real="advisor", prefix="f"),
                "f_advice": self.advice()}

    def mean_actions(self) -> tuple[np.ndarray, np.ndarray]:
        """The advisor's and the learner's mean applied actions at the expert states."""
        s = self.expert_s
        advisor = self.advisor.mean_applied_np(self.norm.normalize(s))
        return np.asarray(advisor), np.asarray(self.ctx.ppo.mean_action(s))

    def advice(self) -> float:
        """How much the learner's reward carries the advice: the mean of ``f_omega(s_e, advisor's
        mean action) - f_omega(s_e, learner's mean action)`` over the expert states (0 where f_omega
        ignores the action)."""
        advisor, learner = self.mean_actions()
        if self.p.f_form == "split":    # the state part cancels: only the policies' log-ratio is left
            return float(np.mean(self.policy_log_ratio(self.expert_s, advisor)
                                 - self.policy_log_ratio(self.expert_s, learner)))
        return float(np.mean(self.f.logits(self.expert_s, advisor) - self.f.logits(self.expert_s, learner)))

    def policy_log_ratio(self, s: np.ndarray, applied: np.ndarray, raw: np.ndarray | None = None,
                         logp_learner: np.ndarray | None = None) -> np.ndarray:
        """``log pi~(a|s) - log pi(a|s)`` of applied actions (``raw``: their pre-squash samples, and
        ``logp_learner``: the learner's log-likelihood of them, where the rollout already has them).
        The two policies are of one family, so a squash's log-det is the same in both and cancels."""
        if raw is None:
            raw = self.advisor.raw_from_applied(applied)
        raw = np.asarray(raw).reshape(len(s), -1)
        with torch.no_grad():
            adv = self.advisor.log_prob_applied(torch.as_tensor(self.norm.normalize(s), dtype=torch.float32),
                                                torch.as_tensor(raw, dtype=torch.float32))
        if logp_learner is None:
            logp_learner = self.ctx.ppo.log_prob_applied(s, raw)
        return adv.double().numpy() - np.asarray(logp_learner, np.float64)

    # -- step 4 ---------------------------------------------------------------------------------
    def reward(self, batch: Batch) -> np.ndarray:
        s = batch.flat("obs")
        if self.p.f_form == "split":
            logit = self.d_state.logits(s) + self.policy_log_ratio(s, batch.flat("act"), batch.flat("raw"),
                                                                   batch.flat("logp_applied"))
            return self.reward_from(logit, batch)
        return self.reward_from(self.f.logits(s, batch.flat("act")), batch)

    # -- step 5 ---------------------------------------------------------------------------------
    def after_policy(self, batch: Batch) -> dict:
        p = self.p
        s, s2 = batch.flat("obs"), batch.flat("next_obs")
        r_red = torch.as_tensor(self.red.score(s, s2), dtype=torch.float32)
        log_ratio = torch.as_tensor(self.d_state.logits(s), dtype=torch.float32)
        if p.advisor_update == "reset":
            stats = {**self.one_step_update(self.step_from),
                     "advisor_reset_steps": len(self.expert_s) * p.advisor_actions}
        elif p.advisor_update == "model":
            model_loss = self.dyn.fit(self.dyn_opt, s, batch.flat("act"), s2, p.model_epochs, self.ctx.rng)
            stats = {**self.one_step_update(self.dyn.predict), "model_loss": model_loss}
        else:
            stats = self.rollout_update(batch, r_red, log_ratio)
        if p.advisor_bc > 0:
            s_bc, a_bc = self.bc_pairs()
            stats["advisor_bc_nll"] = self.ctx.ppo.clone(s_bc, a_bc, p.advisor_bc, len(s_bc), p.advisor_bc_lr,
                                                         self.ctx.rng)
        out = {"red_learner": float(r_red.mean()), "red_learner_max": float(r_red.max()),
               "state_log_ratio_mean": float(log_ratio.mean()), **stats,
               "advisor_action_gap": self.action_gap()}
        if hasattr(self.advisor, "log_std"):
            out["advisor_log_std"] = float(self.advisor.log_std.detach().mean())
        return out

    def bc_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """``advisor-bc``'s targets: ``advisor_actions`` per expert state, the advisor's mean action
        plus the learner's own noise there (in the raw space). Cloning them moves the learner's mean
        onto the advisor's and leaves its spread as it is (cloning the advisor's samples would also
        pull the learner's std to the advisor's, which may sit at its floor)."""
        s = self.expert_state_rows()
        ppo, raw_of = self.ctx.ppo, self.advisor.raw_from_applied
        noise = raw_of(ppo.sample_action(s, self.ctx.rng)) - raw_of(ppo.mean_action(s))
        advisor_mean = self.advisor.act_np(self.norm.normalize(s), None)[0]
        return s, self.advisor.applied_np(advisor_mean + noise).reshape(len(s), -1)

    def computations(self) -> dict:
        # the critic of advisor-gamma > 0 regressed r_RED over its running std before 3dd83c5, its RMS since
        return {"advisor-value-scale": "rms"} if self.multi_step else {}

    def rollout_update(self, batch: Batch, r_red: torch.Tensor, log_ratio: torch.Tensor) -> dict:
        """``awr`` and ``pg``: the advisor's update estimated from the learner's rollout."""
        p = self.p
        signal = r_red if p.advisor_reward == "red" else torch.ones_like(r_red)
        extra = {}
        if self.multi_step:
            signal, extra = self.trajectory_advantage(batch, signal)
        logp_beh = torch.as_tensor(batch.flat("logp_applied"), dtype=torch.float32)
        obs_t = torch.as_tensor(self.norm.normalize(batch.flat("obs")), dtype=torch.float32)
        raw_t = torch.as_tensor(batch.flat("raw"), dtype=torch.float32)
        for _ in range(p.advisor_updates):
            logp_adv = self.advisor.log_prob_applied(obs_t, raw_t)
            if p.advisor_update == "awr":
                loss, stats = advisor_awr_loss(logp_adv, log_ratio, signal, p.advisor_temperature, p.is_weights,
                                               p.is_clip)
            else:
                loss, stats = advisor_surrogate(logp_adv, logp_beh, log_ratio, signal, p.is_weights, p.is_clip,
                                                p.advisor_advantage)
            self.advisor_step(loss)
        self.advisor.sync_numpy()
        return {"advisor_loss": float(loss.detach()), **stats, **extra}

    def trajectory_advantage(self, batch: Batch, signal: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """``advisor-gamma > 0``: each learner action's GAE advantage of ``signal`` (r_RED, or the
        constant of the ablation) under the learner's value of it, ``V``; then ``V`` is fit to the
        GAE returns (``advisor-updates`` epochs of minibatches of 256). ``signal`` is divided by its
        running root mean square, so that ``V`` regresses targets of order 1 whatever r_RED's scale,
        the ablation's constant included (its std is 0); ``V``'s Adam lr is 1e-3 (annealed with the
        advisor's)."""
        p, T, N = self.p, batch.n_steps, batch.n_envs
        r = signal.double().numpy()
        self.red_scale.update(r.reshape(-1, 1))
        r = (r / self.red_scale.rms[0]).reshape(T, N)
        obs = torch.as_tensor(self.norm.normalize(batch.flat("obs")), dtype=torch.float32)
        nxt = torch.as_tensor(self.norm.normalize(batch.flat("next_obs")), dtype=torch.float32)
        with torch.no_grad():
            v = self.red_value(obs).double().numpy().reshape(T, N)
            v_next = self.red_value(nxt).double().numpy().reshape(T, N)
        adv, ret = gae(r, v, v_next, batch.terminated, batch.done, p.advisor_gamma, p.advisor_lambda)
        losses = fit_regression(self.red_value, self.red_value_opt, obs,
                                torch.as_tensor(ret.reshape(-1), dtype=torch.float32), p.advisor_updates, 256,
                                self.ctx.rng)
        return (torch.as_tensor(adv.reshape(-1), dtype=torch.float32),
                {"advisor_value_loss": losses[-1], "advisor_value_mean": float(v.mean())})

    def advisor_step(self, loss: torch.Tensor) -> None:
        """One Adam step of the advisor on ``loss`` (plus its entropy bonus), its log-std floored."""
        p = self.p
        if p.advisor_entropy > 0:
            loss = loss - p.advisor_entropy * self.advisor.mean_entropy(self.expert_t, self.ctx.torch_gen)
        self.advisor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.advisor_opt.step()
        if hasattr(self.advisor, "log_std"):
            with torch.no_grad():
                self.advisor.log_std.clamp_(min=p.advisor_log_std_min)

    def one_step_update(self, step) -> dict:
        """``advisor-update=model`` and ``reset``: Eq. 4 by one-step prediction instead of importance
        sampling. Take ``advisor-actions`` samples of the advisor at each expert state, predict the
        next state with ``step(s, a)`` (the dynamics model, or the l-MDP simulator put into ``s``), and
        score each ``(s_e, s')`` with r_RED. The score-function gradient uses each state's mean score
        as its baseline (``advisor-advantage``); the ``advisor-updates`` Adam steps reuse the samples
        through the ratio ``pi~(a|s) / pi~_old(a|s)``, so the first step is the on-policy gradient."""
        p = self.p
        s = self.expert_state_rows()
        obs = self.norm.normalize(s)
        raw, _ = self.advisor.act_np(obs, self.ctx.rng)
        r = self.red.score(s, step(s, self.advisor.applied_np(raw).reshape(len(s), -1)))
        per_state = r.reshape(-1, p.advisor_actions)
        if p.advisor_advantage == "none":
            adv = per_state
        else:
            adv = per_state - per_state.mean(1, keepdims=True)
            if p.advisor_advantage == "standardized":
                adv = adv / max(float(adv.std()), 1e-12)
        obs_t, raw_t = torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(raw, dtype=torch.float32)
        adv_t = torch.as_tensor(adv.reshape(-1), dtype=torch.float32)
        with torch.no_grad():
            logp_old = self.advisor.log_prob_applied(obs_t, raw_t)
        for _ in range(p.advisor_updates):
            loss = -(torch.exp(self.advisor.log_prob_applied(obs_t, raw_t) - logp_old) * adv_t).mean()
            self.advisor_step(loss)
        self.advisor.sync_numpy()
        return {"advisor_loss": float(loss.detach()), "advisor_objective": float(r.mean())}

    def step_from(self, s_e: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The l-MDP's next observation after ``actions[i]`` from the state of observation ``s_e[i]``."""
        if getattr(self, "_probe_env", None) is None:
            self._probe_env = self.ctx.make_env()
            self._probe_env.reset(seed=0)
        env, task = self._probe_env, self.ctx.task
        nxt = []
        for s, a in zip(s_e, actions):
            set_state_from_obs(env, task, s)
            nxt.append(env.step(a)[0])
        return np.array(nxt)

    def action_gap(self) -> float:
        """Mean distance between the advisor's and the learner's mean applied actions at the expert
        states (how far the advisor's advice is from what the learner does there)."""
        advisor, learner = self.mean_actions()
        return float(np.linalg.norm(learner.astype(np.float64) - advisor.astype(np.float64), axis=-1).mean())

    def extra_policies(self) -> dict:
        return {"advisor": (self.advisor, self.norm)}

    # -- diagnostics (reporting only) -----------------------------------------------------------
    def episode_metrics(self, episodes: list) -> dict:
        """Mean r_RED of a policy's closed-loop transitions in the l-MDP."""
        s = np.concatenate([e[0] for e in episodes])
        s2 = np.concatenate([e[1] for e in episodes])
        return {"red": float(self.red.score(s, s2).mean())}

    def probe(self, policies: dict) -> dict:
        """Eq. 4 itself, where the task allows it: put the l-MDP into each expert state ``s_e``, take
        the policy's mean action, and score the step with r_RED. ``advisor_red_onestep`` is what
        the advisor is trained to maximize; ``eval_red_onestep`` the same for the learner."""
        task = self.ctx.task
        if task is None or task.obs_qpos_skip is None or self.ctx.make_env is None:
            return {}
        s_e = np.asarray(self.ctx.demos.observations, np.float64)
        out = {}
        for name, (pol, normalize) in policies.items():
            act = pol.mean_applied_np(normalize(s_e))
            nxt = self.step_from(s_e, act)
            out[f"{name}_red_onestep"] = float(self.red.score(s_e, nxt).mean())
            if name == "advisor" and self.p.advisor_update == "model":
                out["model_error_advisor"] = self.dyn.error(s_e, act, nxt)
        return out

__all__ = ["AILO", "AILOParams", "advisor_awr_loss", "advisor_surrogate", "importance_weights"]
