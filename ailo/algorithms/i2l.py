"""I2L: Indirect Imitation Learning (Gangwani & Peng; ICLR 2020, "State-only imitation with
transition dynamics mismatch").

Rather than match the expert's states directly (impossible under a dynamics mismatch), the learner
imitates an *intermediate* distribution: a priority buffer ``B`` of its own l-MDP trajectories,
those whose states are closest to the expert's in a Wasserstein sense. Since ``B`` holds learner
trajectories, it has actions, and the imitation of ``B`` is ordinary GAIL on ``(s, a)``.
Per iteration, on the shared loop:

1. roll out ``pi`` in the l-MDP (the trainer); :func:`split_trajectories` returns the episodes
   that finished in the batch, whole: an episode still running at the end of a rollout is carried
   over and continued by the next one;
2. :meth:`I2L.update_models`, buffer update: every trajectory in ``B`` is re-scored with the current
   critic and every new one scored, ::

       (I1)  score(tau) = sum_{s in tau} W(s)        (s_0 ... s_T: every state tau visited)

   and ``B`` keeps the ``buffer_trajectories`` best (ties: the older first), fewer if their total
   length would pass ``buffer_capacity`` transitions (the best one is always kept);
3. the Wasserstein critic (WGAN-GP; Gulrajani et al. 2017), ``critic_updates`` Adam steps of ::

       (I2)  min_W  E_{s~B}[W(s)] - E_{s~rho_e}[W(s)] + critic_gp * E_{s^}[(||grad W(s^)|| - 1)^2]
                    + critic_nonneg * (E_B[max(-W, 0)] + E_e[max(-W, 0)])

   with ``s^`` uniform on segments between expert and buffer states (the mixing weights drawn from
   the run's torch generator), so ``E_e[W] - E_B[W]`` estimates ``W_1(rho_e, rho_B)`` on states.
   A critic is defined up to a constant, and (I1) sums it over a trajectory, so the last term (the
   I2L authors' code has it) keeps ``W`` non-negative: a longer trajectory through expert-like
   states then scores higher, not lower. With ``critic_form="clip"`` the critic is the I2L
   authors': no gradient penalty, every weight clamped to ``+-critic_clip`` after each RMSprop
   step, raw states in;
4. the discriminator ``D(s, a)`` (the shared :class:`ailo.rewards.Discriminator`, one-hot actions for
   discrete spaces): ``disc_updates`` steps of the logistic loss with the R1 penalty, buffer pairs
   labelled 1 (real) and the batch's pairs labelled 0 ::

       (I3)  max_D  E_{(s,a)~B}[log D(s, a)] + E_{(s,a)~pi}[log(1 - D(s, a))]

5. :meth:`I2L.reward`: ``r_t = reward_form(logit D(s_t, a_t))`` and the shared MaxEnt PPO.

The critic and the discriminator see states through the demonstrations' fixed normalizer.
``D(s, a)`` (not ``D(s, s')``) follows the I2L paper: ``B``'s actions are real l-MDP actions. The
buffer is part of :meth:`I2L.state_dict`, so a resumed run continues with the same buffer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ailo.algorithms.adversarial import Adversarial, DiscParams, disc_metrics
from ailo.config import setting
from ailo.rollout import Batch

KEYS = ("obs", "act", "next_obs")
CRITIC_FORMS = ("gp", "clip")
CRITIC_GRAD_CLIP = 10.0
"""Norm at which the clip critic's gradient is clipped before each step (the I2L authors' value)."""
# what each form-specific setting needs to be read (``only`` of ailo.config.setting)
_GP = (lambda p: p.critic_form == "gp", "critic-form=gp")
_CLIP = (lambda p: p.critic_form == "clip", "critic-form=clip")


@dataclass
class I2LParams(DiscParams):
    """Hyperparameters of I2L: the shared discriminator family, the critic and the priority buffer."""

    critic_lr: float = setting(3e-5, "Learning rate of the Wasserstein critic W(s) (Adam; RMSprop with critic-form=clip). "
                                     "3e-5 since results/hopper_reporting_checks/i2l/ (1e-4 before).", min=0.0)
    critic_updates: int = setting(5, "Critic gradient steps per iteration (I2).", min=1)
    critic_batch: int = setting(128, "States of each side (expert, buffer) per critic minibatch, drawn with "
                                     "replacement.", min=1)
    critic_hidden: tuple = setting((128, 128, 128), "Hidden layers of the critic MLP (tanh).", min=1)
    critic_form: str = setting("gp", "gp | clip: how the critic is kept 1-Lipschitz. gp is WGAN-GP (Gulrajani et al. "
                                     "2017) on states through the demonstrations' normalizer, trained by Adam; clip "
                                     "is the original WGAN's weight clipping, as the I2L authors' code has it: raw "
                                     "states, RMSprop, every weight clamped to +-critic-clip after each step, the "
                                     "gradient's norm clipped at 10 (docs/algorithms/i2l.md).",
                               choices=CRITIC_FORMS, before="gp")
    critic_gp: float = setting(10.0, "Weight of the critic's WGAN-GP gradient penalty (I2).", min=0.0, only=_GP)
    critic_clip: float = setting(0.05, "The bound on every critic weight with critic-form=clip.", min=0.0,
                                 min_exclusive=True, before=0.05, only=_CLIP)
    critic_nonneg: float = setting(2.0, "Weight of the penalty on negative critic values (I2), which anchors W's "
                                        "free constant.", min=0.0)
    buffer_trajectories: int = setting(5, "k: the priority buffer keeps the k best-scored learner trajectories.",
                                       min=1)
    buffer_capacity: int = setting(10_000, "Most transitions the buffer holds: lower-ranked trajectories are left "
                                           "out past it.", min=1)


def split_trajectories(batch: Batch, carry: list[dict | None] | None = None) -> tuple[list[dict], list[dict | None]]:
    """The batch's *finished* trajectories, env by env in time order, and what is still running.

    ``carry[n]`` is env ``n``'s unfinished trajectory from earlier batches (``None`` if there is
    none): it is continued by this batch's first steps. A trajectory ends after a step whose
    ``done`` flag is set; the steps after an env's last end are returned as its new carry, so every
    trajectory that reaches the buffer is a whole episode.
    """
    carry = list(carry) if carry is not None else [None] * batch.n_envs
    done = batch.done
    out, rest = [], []
    for n in range(batch.n_envs):
        ends = list(np.flatnonzero(done[:, n]) + 1)
        start = 0
        for end in ends:
            piece = {k: np.array(getattr(batch, k)[start:end, n], dtype=np.float64) for k in KEYS}
            if carry[n] is not None:
                piece = {k: np.concatenate([carry[n][k], piece[k]]) for k in KEYS}
                carry[n] = None
            out.append(piece)
            start = end
        if start < batch.n_steps:
            piece = {k: np.array(getattr(batch, k)[start:, n], dtype=np.float64) for k in KEYS}
            if carry[n] is not None:
                piece = {k: np.concatenate([carry[n][k], piece[k]]) for k in KEYS}
            carry[n] = piece
        rest.append(carry[n])
    return out, rest


def trajectory_states(traj: dict) -> np.ndarray:
    """``s_0 ... s_T``: the trajectory's observations and its last successor."""
    return np.concatenate([traj["obs"], traj["next_obs"][-1:]])


class PriorityBuffer:
    """The top-``k`` trajectories by score, at most ``capacity`` transitions in all (see (I1))."""

    def __init__(self, k: int, capacity: int):
        self.k, self.capacity = int(k), int(capacity)
        self.trajs: list[dict] = []
        self.scores = np.zeros(0)
        self.ids = np.zeros(0, dtype=np.int64)
        """Insertion order of each kept trajectory (breaks ties in favour of the older)."""
        self.next_id = 0

    def __len__(self) -> int:
        return len(self.trajs)

    @property
    def transitions(self) -> int:
        return sum(len(t["obs"]) for t in self.trajs)

    def update(self, new: list[dict], score_fn) -> np.ndarray:
        """Re-score the kept trajectories and the ``new`` ones with ``score_fn(list_of_trajs) -> scores``
        and keep the best; returns the new trajectories' scores."""
        pool = self.trajs + list(new)
        ids = np.concatenate([self.ids, self.next_id + np.arange(len(new), dtype=np.int64)])
        self.next_id += len(new)
        if not pool:
            return np.zeros(0)
        scores = np.asarray(score_fn(pool), dtype=np.float64)
        order = np.lexsort((ids, -scores))           # best score first; ties: older first
        keep, total = [], 0
        for i in order[: self.k]:
            n = len(pool[i]["obs"])
            if keep and total + n > self.capacity:
                break
            keep.append(int(i))
            total += n
        self.trajs = [pool[i] for i in keep]
        self.scores = scores[keep]
        self.ids = ids[keep]
        return scores[len(pool) - len(new):]

    def flat(self, key: str) -> np.ndarray:
        return np.concatenate([t[key] for t in self.trajs])

    def states(self) -> np.ndarray:
        return np.concatenate([trajectory_states(t) for t in self.trajs])

    def state_dict(self) -> dict:
        lengths = np.array([len(t["obs"]) for t in self.trajs], dtype=np.int64)
        state = {"lengths": lengths, "scores": self.scores.copy(), "ids": self.ids.copy(), "next_id": self.next_id}
        for key in KEYS:
            state[key] = self.flat(key) if self.trajs else np.zeros((0, 0))
        return state

    def load_state_dict(self, state: dict) -> None:
        lengths = np.asarray(state["lengths"], dtype=np.int64)
        cuts = np.cumsum(lengths)[:-1]
        arrays = {k: np.split(np.array(state[k], dtype=np.float64), cuts) for k in KEYS} if len(lengths) else {}
        self.trajs = [{k: arrays[k][i] for k in KEYS} for i in range(len(lengths))]
        self.scores = np.array(state["scores"], dtype=np.float64)
        self.ids = np.array(state["ids"], dtype=np.int64)
        self.next_id = int(state["next_id"])


class IdentityNorm:
    """The normalizer of a net that sees raw states (``critic-form=clip``)."""

    @staticmethod
    def normalize(x: np.ndarray) -> np.ndarray:
        return np.asarray(x, np.float64)


class I2L(Adversarial):
    name = "i2l"
    Params = I2LParams
    state = ("critic", "critic_opt", "d", "d_opt", "buffer", "carry")

    def build(self) -> None:
        p = self.p
        if p.critic_form == "clip":     # raw states, RMSprop: the I2L authors' WGAN critic
            self.critic = self.discriminator(hidden=p.critic_hidden, norm=IdentityNorm())
            rmsprop = torch.optim.RMSprop(self.critic.parameters(), lr=p.critic_lr)
            self.critic_opt = self.own_optimizer(rmsprop, p.critic_lr)
            self.clip_critic_weights()
        else:
            self.critic = self.discriminator(hidden=p.critic_hidden)
            self.critic_opt = self.adam(self.critic, p.critic_lr)
        self.d = self.discriminator(use_action=True)
        self.d_opt = self.adam(self.d, p.disc_lr)
        self.buffer = PriorityBuffer(p.buffer_trajectories, p.buffer_capacity)
        self.carry: list[dict | None] | None = None
        """Each env's episode still running at the end of the last rollout (None before the first)."""
        self.x_expert = self.critic.features(self.expert_states())

    # -- (I1) -----------------------------------------------------------------------------------
    def score(self, trajs: list[dict]) -> np.ndarray:
        """Summed critic value over each trajectory's states, one critic pass over all of them."""
        states = [trajectory_states(t) for t in trajs]
        w = self.critic.logits(np.concatenate(states))
        starts = np.cumsum([0] + [len(s) for s in states[:-1]])
        return np.add.reduceat(w, starts)

    # -- (I2) -----------------------------------------------------------------------------------
    def clip_critic_weights(self) -> None:
        """``critic-form=clip``: clamp every weight and bias of the critic to ``+-critic-clip``."""
        with torch.no_grad():
            for w in self.critic.parameters():
                w.clamp_(-self.p.critic_clip, self.p.critic_clip)

    def train_critic(self, x_expert: torch.Tensor, x_buffer: torch.Tensor) -> dict:
        p, rng, gen = self.p, self.ctx.rng, self.ctx.torch_gen
        clip = p.critic_form == "clip"
        totals = np.zeros(3)
        for _ in range(p.critic_updates):
            xe = x_expert[torch.as_tensor(rng.integers(0, len(x_expert), p.critic_batch))]
            xb = x_buffer[torch.as_tensor(rng.integers(0, len(x_buffer), p.critic_batch))]
            w_e, w_b = self.critic(xe), self.critic(xb)
            loss = w_b.mean() - w_e.mean()
            if clip:
                gp = torch.zeros(())
            else:
                mix = torch.rand((p.critic_batch, 1), generator=gen)
                x_hat = (mix * xe + (1 - mix) * xb).requires_grad_(True)
                (grad,) = torch.autograd.grad(self.critic(x_hat).sum(), x_hat, create_graph=True)
                gp = (grad.norm(dim=-1) - 1).pow(2).mean()
                loss = loss + p.critic_gp * gp
            if p.critic_nonneg > 0:
                loss = loss + p.critic_nonneg * ((-w_b).clamp_min(0).mean() + (-w_e).clamp_min(0).mean())
            self.critic_opt.zero_grad(set_to_none=True)
            loss.backward()
            if clip:
                torch.nn.utils.clip_grad_norm_(self.critic.parameters(), CRITIC_GRAD_CLIP)
            self.critic_opt.step()
            if clip:
                self.clip_critic_weights()
            totals += [float(loss.detach()), float((w_e.mean() - w_b.mean()).detach()), float(gp.detach())]
        totals /= p.critic_updates
        return {"critic_loss": float(totals[0]), "critic_wasserstein": float(totals[1]),
                "critic_grad_penalty": float(totals[2])}

    def update_models(self, batch: Batch) -> dict:
        finished, self.carry = split_trajectories(batch, self.carry)
        new_scores = self.buffer.update(finished, self.score)
        if not len(self.buffer):
            return {"buffer_trajectories": 0}   # no episode has finished yet: nothing to imitate
        out = self.train_critic(self.x_expert, self.critic.features(self.buffer.states()))
        x_buffer = self.d.features(self.buffer.flat("obs"), self.buffer.flat("act"))
        x_learner = self.d.features(batch.flat("obs"), batch.flat("act"))
        out.update(disc_metrics(self.fit(self.d, self.d_opt, x_buffer, x_learner), real="buffer"))
        out.update({"buffer_trajectories": len(self.buffer),
                    "buffer_transitions": self.buffer.transitions,
                    "buffer_score_mean": float(self.buffer.scores.mean()),
                    "buffer_score_min": float(self.buffer.scores.min()),
                    "batch_score_mean": float(new_scores.mean()) if len(new_scores) else float("nan")})
        return out

    # -- step 5 ---------------------------------------------------------------------------------
    def reward(self, batch: Batch) -> np.ndarray:
        if not len(self.buffer):
            return np.zeros((batch.n_steps, batch.n_envs))
        return self.reward_from(self.d.logits(batch.flat("obs"), batch.flat("act")), batch)


__all__ = ["I2L", "I2LParams", "PriorityBuffer", "split_trajectories", "trajectory_states"]
