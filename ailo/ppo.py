"""MaxEnt PPO: the one policy optimizer every algorithm uses.

The objective is the source reward ``r_t`` plus ``alpha`` times the policy's entropy, where ``r_t``
comes from a pluggable source (the env for expert training and the ``rl`` oracle; a learned reward
for the imitation algorithms) and ``alpha`` is tuned toward the entropy target ``-|A|`` as in SAC
(Haarnoja et al. 2018): it falls while the entropy is above the target and rises below it.

Choices written down here (docs/ppo.md has the reasons):

* The policy is bounded by default (``policy=tanh``): its entropy is that of the action the env
  applies, so the target means what it says (an unbounded Gaussian earns entropy by widening past
  the bounds, where every sample is clipped to the same action).
* The entropy term is ``-alpha log pi(a_t|s_t)`` in each step's reward (``entropy_bonus=reward``) or
  ``alpha * H(pi(.|s))`` in the loss (``entropy_bonus=loss``).
* ``log(alpha)`` integrates the entropy gap without momentum, floored at ``alpha_min``: with Adam on
  SAC's loss, alpha decayed for as long as the entropy was above the target, overshot when it fell
  below, and could sit at its cap while the entropy stayed off the target.
* The observation normalizer is frozen during a rollout and updated with the rollout's states right
  before the update; the PPO "old" log-probabilities and values are then recomputed under the new
  statistics, so every ratio starts at exactly 1. The behaviour log-probs stored in the batch stay
  untouched for importance weights.
* ``normalize_reward`` divides the source reward by the running std of the discounted return
  (Engstrom et al. 2020's reward scaling).
* Advantages are normalized once per rollout (not per minibatch); the gradient norm is clipped at
  ``max_grad_norm``. Loss diagnostics (approx KL, clip fraction) are those of the last epoch.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from ailo.config import check, setting
from ailo.errors import AiloError
from ailo.nets import POLICY_KINDS, RunningNorm, ValueNet, default_entropy_target, make_policy
from ailo.rollout import Batch, gae


ENTROPY_BONUSES = ("loss", "reward")


@dataclass
class PPOConfig:
    """Hyperparameters of MaxEnt PPO: the one recipe every algorithm and the benchmarks use."""

    n_envs: int = setting(4, "Environments stepped in lock-step.", min=1)
    n_steps: int = setting(512, "Rollout length per env per iteration.", min=1)
    env_workers: int = setting(1, "Processes stepping the envs (1: all in this process); results do not depend on it.",
                               min=1)
    minibatch: int = setting(64, "Minibatch size of the PPO update.", min=1)
    epochs: int = setting(10, "Passes over the rollout per iteration.", min=1)
    lr: float = setting(3e-4, "Adam learning rate of policy and critic.", min=0.0)
    lr_anneal: bool = setting(True, "Decay the learning rate linearly to 0 over the run.")
    gamma: float = setting(0.99, "Discount factor.", min=0.0, max=1.0)
    gae_lambda: float = setting(0.95, "GAE lambda.", min=0.0, max=1.0)
    clip: float = setting(0.2, "PPO ratio clipping.", min=0.0, min_exclusive=True)
    vf_coef: float = setting(0.5, "Weight of the value loss.", min=0.0)
    max_grad_norm: float = setting(0.5, "Gradient-norm clip of each update.", min=0.0, min_exclusive=True)
    target_kl: float | None = setting(None, "Stop an iteration's epochs once a minibatch's approx KL exceeds "
                                            "1.5 x target-kl (none: never).", min=0.0, min_exclusive=True,
                                      optional=True)
    hidden: tuple = setting((64, 64), "Hidden layers of policy and critic (tanh).", min=1)
    policy: str = setting("tanh", "Continuous-action policy family: tanh (a Gaussian squashed into the action "
                                  "bounds, whose entropy is the applied action's) or gaussian (clipped by the env).",
                          choices=POLICY_KINDS)
    init_alpha: float = setting(1e-3, "Initial entropy coefficient.", min=0.0, min_exclusive=True)
    alpha_lr: float = setting(5e-2, "Step size of log(alpha): per iteration it moves by alpha-lr x alpha-updates "
                                    "per nat of entropy gap (an integral controller; 0 keeps alpha fixed).", min=0.0)
    alpha_min: float = setting(1e-4, "Floor of alpha, so it can climb back within a few iterations once the entropy "
                                     "falls below the target.", min=0.0, min_exclusive=True)
    alpha_updates: int = setting(5, "Steps on log(alpha) per iteration.", min=0)
    entropy_bonus: str = setting("reward", "How the entropy term enters PPO: reward (-alpha log pi(a|s) in each "
                                           "step's reward, the paper's MaxEnt RL) or loss (alpha H(pi(.|s)) in the "
                                           "objective).", choices=ENTROPY_BONUSES)
    entropy_absorbing: bool = setting(False, "With entropy-bonus=reward, a terminal step also gets gamma / (1 - gamma) "
                                             "times the rollout's mean entropy reward, as if the policy went on "
                                             "paying (or earning) it in an absorbing state: ending an episode then "
                                             "neither dodges the MaxEnt term nor collects it (docs/ppo.md).",
                                      before=False)
    entropy_target: float | None = setting(None, "Target entropy (none: the task's own where it has one, Hopper's "
                                                 "-6, the grid's 0.2; else -|A| for continuous actions, 0.5 log n "
                                                 "for discrete; experts keep -|A|).", optional=True)
    normalize_obs: bool = setting(True, "Running normalization of the learner's observations.")
    normalize_reward: bool = setting(True, "Divide the reward by the running std of the discounted return.")

    def __post_init__(self) -> None:
        check(self)
        if self.minibatch > self.batch_size:
            raise AiloError(f"minibatch {self.minibatch} exceeds the rollout of {self.n_envs} envs x {self.n_steps} "
                            f"steps = {self.batch_size}: lower --minibatch or raise --n-steps")
        if self.entropy_absorbing and self.entropy_bonus != "reward":
            raise AiloError("entropy-absorbing applies to the entropy term in the reward: drop it or set "
                            "entropy-bonus=reward")
        if self.init_alpha < self.alpha_min:
            raise AiloError(f"init-alpha {self.init_alpha:g} is below alpha-min {self.alpha_min:g}: raise init-alpha")

    @property
    def batch_size(self) -> int:
        return self.n_envs * self.n_steps


def linear_decay(opt: torch.optim.Optimizer, base_lr: float, progress: float) -> None:
    """Set ``opt``'s lr to ``base_lr * (1 - progress)`` (0 past the end): the ``lr_anneal``
    schedule of PPO and of the algorithms' own networks."""
    for g in opt.param_groups:
        g["lr"] = base_lr * max(1.0 - progress, 0.0)


class MaxEntPPO:
    """Policy, critic, normalizer and entropy coefficient, with their optimizers."""

    def __init__(self, obs_space: gym.Space, act_space: gym.Space, cfg: PPOConfig, total_iterations: int = 1):
        self.cfg = cfg
        self.policy = make_policy(obs_space, act_space, cfg.hidden, cfg.policy)
        self.value = ValueNet(obs_space.shape[0], cfg.hidden)
        self.obs_norm = RunningNorm(obs_space.shape[0])
        self.params = list(self.policy.parameters()) + list(self.value.parameters())
        self.opt = torch.optim.Adam(self.params, lr=cfg.lr, eps=1e-5, fused=True)
        self.log_alpha = torch.tensor(float(np.log(cfg.init_alpha)), requires_grad=True)
        self.alpha_opt = torch.optim.SGD([self.log_alpha], lr=cfg.alpha_lr)
        self._log_alpha_min = float(np.log(cfg.alpha_min))
        self.entropy_target = cfg.entropy_target if cfg.entropy_target is not None else default_entropy_target(act_space)
        self.ret_norm = RunningNorm(1)
        self.ret_acc = np.zeros(cfg.n_envs)
        self.total_iterations = max(1, int(total_iterations))
        self.iteration = 0
        self.bc_opt: torch.optim.Optimizer | None = None
        """Behavioural cloning's optimizer (:meth:`clone`), created on first use."""

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return self.obs_norm.normalize(obs) if self.cfg.normalize_obs else obs

    def observe(self, obs: np.ndarray) -> None:
        """Update the observation normalizer with raw observations (what :meth:`update` does first)."""
        if self.cfg.normalize_obs:
            self.obs_norm.update(obs)

    def clone(self, obs: np.ndarray, actions: np.ndarray, updates: int, batch: int, lr: float,
              rng: np.random.Generator, log_std_min: float | None = None) -> float:
        """Behavioural cloning: ``updates`` Adam steps (lr ``lr``, minibatches of ``batch`` drawn with
        replacement) maximizing the policy's likelihood of the applied ``actions`` at raw ``obs``;
        the log-std is floored at ``log_std_min`` after each. Returns the mean negative log-likelihood.
        The optimizer is the policy's own, kept across calls (and in checkpoints)."""
        policy = self.policy
        if self.bc_opt is None:
            self.bc_opt = torch.optim.Adam(policy.parameters(), lr=lr)
        x = torch.as_tensor(self.normalize(obs), dtype=torch.float32)
        y = torch.as_tensor(policy.raw_from_applied(actions), dtype=torch.float32)
        total = 0.0
        for _ in range(updates):
            idx = torch.as_tensor(rng.integers(0, len(x), batch))
            loss = -policy.log_prob(x[idx], y[idx]).mean()
            self.bc_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.bc_opt.step()
            if log_std_min is not None and hasattr(policy, "log_std"):
                with torch.no_grad():
                    policy.log_std.clamp_(min=log_std_min)
            total += float(loss.detach())
        policy.sync_numpy()
        return total / updates

    @property
    def log_std(self) -> float | None:
        """The Gaussian policy's mean log-std (None for a categorical policy)."""
        return float(self.policy.log_std.detach().mean()) if hasattr(self.policy, "log_std") else None

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        """The learner's mean (evaluation) action at raw observations ``obs``, as the env applies it."""
        return self.policy.mean_applied_np(self.normalize(obs))

    def sample_action(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """An action drawn from the learner at raw observations ``obs``, as the env applies it."""
        return self.policy.applied_np(self.policy.act_np(self.normalize(obs), rng)[0])

    def log_prob_applied(self, obs: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """The learner's log-likelihood, at raw observations ``obs``, of the applied actions made of the
        raw samples ``raw``."""
        with torch.no_grad():
            o = torch.as_tensor(self.normalize(obs), dtype=torch.float32)
            return self.policy.log_prob_applied(o, torch.as_tensor(raw, dtype=torch.float32)).numpy()

    # -- the pluggable reward --------------------------------------------------------------------
    def shaped_reward(self, batch: Batch, reward: np.ndarray) -> np.ndarray:
        """``r_t`` scaled by the return std if configured, minus ``alpha log pi(a_t|s_t)`` with
        ``entropy_bonus = reward``; with ``entropy_absorbing`` each terminal step also gets
        ``gamma / (1 - gamma)`` times the batch's mean entropy reward."""
        reward = np.asarray(reward, dtype=np.float64)
        if self.cfg.normalize_reward:
            rets = np.empty_like(reward)
            for t in range(reward.shape[0]):
                self.ret_acc = self.ret_acc * self.cfg.gamma + reward[t]
                rets[t] = self.ret_acc
                self.ret_acc[batch.done[t]] = 0.0
            self.ret_norm.update(rets.reshape(-1, 1))
            reward = reward / np.sqrt(self.ret_norm.var[0] + 1e-8)
        if self.cfg.entropy_bonus != "reward":
            return reward
        entropy_reward = -self.alpha * batch.logp
        if self.cfg.entropy_absorbing:
            g = self.cfg.gamma
            entropy_reward = entropy_reward + batch.terminated * (g / (1.0 - g) * float(entropy_reward.mean()))
        return reward + entropy_reward

    # -- one PPO iteration -----------------------------------------------------------------------
    def update(self, batch: Batch, reward: np.ndarray, rng: np.random.Generator) -> dict:
        """One MaxEnt PPO update on ``batch`` with source reward ``reward`` (shape ``(T, N)``)."""
        cfg = self.cfg
        shaped = self.shaped_reward(batch, reward)
        if cfg.normalize_obs:
            self.obs_norm.update(batch.flat("obs"))
        T, N = batch.n_steps, batch.n_envs
        obs = torch.as_tensor(self.normalize(batch.flat("obs")), dtype=torch.float32)
        nxt = torch.as_tensor(self.normalize(batch.flat("next_obs")), dtype=torch.float32)
        act = torch.as_tensor(batch.flat("raw"), dtype=torch.float32)
        with torch.no_grad():
            v = self.value(obs).numpy().reshape(T, N).astype(np.float64)
            v_next = self.value(nxt).numpy().reshape(T, N).astype(np.float64)
            logp_old = self.policy.log_prob(obs, act)
        adv, ret = gae(shaped, v, v_next, batch.terminated, batch.done, cfg.gamma, cfg.gae_lambda)
        adv_t = torch.as_tensor(adv.reshape(-1), dtype=torch.float32)
        ret_t = torch.as_tensor(ret.reshape(-1), dtype=torch.float32)

        if cfg.lr_anneal:
            linear_decay(self.opt, cfg.lr, self.iteration / self.total_iterations)

        n = T * N
        entropy_in_loss = cfg.entropy_bonus == "loss"
        alpha = self.alpha
        eps = torch.as_tensor(rng.standard_normal((n, act.shape[-1])), dtype=torch.float32) if entropy_in_loss else None
        adv_t = (adv_t - adv_t.mean()) / (adv_t.std() + 1e-8)
        clip_lo, clip_hi = 1.0 - cfg.clip, 1.0 + cfg.clip
        sums = torch.zeros(4)
        steps = 0
        epochs_run = 0
        stop = False
        for epoch in range(cfg.epochs):
            perm = torch.as_tensor(rng.permutation(n))
            # diagnostics of the last pass only (they cost ops on the hot path); with target_kl
            # every pass computes them, and the one that stopped early is reported
            track = cfg.target_kl is not None or epoch == cfg.epochs - 1
            if track:
                sums.zero_()
                steps = 0
            epochs_run += 1
            for start in range(0, n - cfg.minibatch + 1, cfg.minibatch):
                idx = perm[start:start + cfg.minibatch]
                o = obs[idx]
                log_ratio = self.policy.log_prob(o, act[idx]) - logp_old[idx]
                ratio = log_ratio.exp()
                a = adv_t[idx]
                pg_loss = -torch.min(ratio * a, ratio.clamp(clip_lo, clip_hi) * a).mean()
                v_loss = (self.value(o) - ret_t[idx]).pow(2).mean()
                if track:
                    with torch.no_grad():
                        kl = ((ratio - 1) - log_ratio).mean()
                    if cfg.target_kl is not None and float(kl) > 1.5 * cfg.target_kl:
                        stop = True
                        break
                loss = pg_loss + cfg.vf_coef * v_loss
                if entropy_in_loss:
                    loss = loss - alpha * self.policy.entropy_terms(o, eps[idx]).mean()
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(self.params, cfg.max_grad_norm, foreach=True)
                self.opt.step()
                if track:
                    with torch.no_grad():
                        sums += torch.stack([pg_loss, v_loss, kl, ((ratio - 1).abs() > cfg.clip).float().mean()])
                    steps += 1
            if stop:
                break
        sums = (sums / max(steps, 1)).tolist()
        stats = {"policy_loss": sums[0], "value_loss": sums[1], "approx_kl": sums[2], "clip_frac": sums[3],
                 "ppo_epochs": epochs_run if not stop else epochs_run - 1 + steps / max(n // cfg.minibatch, 1)}

        # entropy coefficient: log(alpha) integrates the gap H - H_target (SAC's J(alpha) = alpha * (H - H_target)
        # has the same sign of gradient; on log(alpha) its steps would shrink with alpha itself)
        ent = self.policy.entropy_estimate(obs, rng)
        for _ in range(cfg.alpha_updates):
            alpha_loss = self.log_alpha * (ent - self.entropy_target)
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            with torch.no_grad():
                self.log_alpha.clamp_(self._log_alpha_min, 2.0)
        self.policy.sync_numpy()
        self.iteration += 1
        var_ret = float(np.var(ret))
        stats.update({
            "entropy": ent,
            "alpha": self.alpha,
            "explained_variance": float(1 - np.var(ret - v) / var_ret) if var_ret > 0 else 0.0,
            "ppo_reward_mean": float(np.mean(reward)),
        })
        return stats

    # -- state ----------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "policy": self.policy.state_dict(),
            "value": self.value.state_dict(),
            "opt": self.opt.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "obs_norm": self.obs_norm.state_dict(),
            "ret_norm": self.ret_norm.state_dict(),
            "ret_acc": self.ret_acc.copy(),
            "iteration": self.iteration,
            "bc_opt": self.bc_opt.state_dict() if self.bc_opt is not None else None,
        }

    def load_state_dict(self, state: dict) -> None:
        self.policy.load_state_dict(state["policy"])
        self.value.load_state_dict(state["value"])
        self.opt.load_state_dict(state["opt"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.ret_norm.load_state_dict(state["ret_norm"])
        self.ret_acc = np.array(state["ret_acc"], dtype=np.float64)
        self.iteration = int(state["iteration"])
        if state.get("bc_opt") is not None:
            self.bc_opt = torch.optim.Adam(self.policy.parameters())
            self.bc_opt.load_state_dict(state["bc_opt"])
        self.policy.sync_numpy()
