"""GAIfO: Generative Adversarial Imitation from Observation (Torabi, Warnell, Stone; 2018b).

GAIL's objective with the state-action discriminator replaced by one on state transitions, so no
expert actions are needed: the JS divergence between the state-transition distributions
``rho_pi(s, s')`` (learner, l-MDP) and ``rho_e(s, s')`` (expert, e-MDP) is minimized (AILO paper,
Section 2.1)::

    min_pi max_D  E_{rho_e(s,s')}[log D(s, s')] + E_{rho_pi(s,s')}[log(1 - D(s, s'))] - lambda H(pi)

(written with ``D = P(expert)``, the convention of :mod:`ailo.rewards`). Algorithm 1 of Torabi
2018b, per iteration, on the shared loop:

1. roll out ``pi`` in the l-MDP, keeping its transitions ``tau = {(s, s')}`` (the trainer);
2. :meth:`GAIfO.update_models`: ``disc_updates`` Adam steps on the classifier loss above, expert
   transitions from the demonstrations labelled 1, learner transitions of ``tau`` labelled 0, plus the
   R1 gradient penalty on the expert transitions (the regularizer shared with AILO, SPEC section 3);
3. :meth:`GAIfO.reward`: ``r_t = reward_form(logit D(s_t, s_t'))`` (``gail``: ``-log(1 - D)``);
4. the policy step: the shared MaxEnt PPO on ``r_t - alpha log pi(a_t|s_t)`` (Torabi uses TRPO;
   every method here shares one policy optimizer so comparisons differ only in the algorithm).

States enter ``D`` through the demonstrations' fixed normalizer (:meth:`ailo.demos.Demos.state_normalizer`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ailo.algorithms.adversarial import DiscParams, batch_reward, disc_metrics
from ailo.algorithms.base import Algorithm, Context
from ailo.rewards import Discriminator, make_optimizer, train_classifier
from ailo.rollout import Batch


@dataclass
class GAIfOParams(DiscParams):
    """Hyperparameters of GAIfO: only the discriminator's (SPEC section 3 defaults)."""


class GAIfO(Algorithm):
    name = "gaifo"
    Params = GAIfOParams

    def __init__(self, ctx: Context, params: GAIfOParams):
        super().__init__(ctx, params)
        params.check()
        demos = ctx.demos
        self.norm = demos.state_normalizer()
        self.d = Discriminator(ctx.obs_space.shape[0], 1, self.norm, use_state=True, use_next_state=True,
                               hidden=params.disc_hidden)
        self.d_opt = make_optimizer(self.d, params.disc_lr)
        self.x_expert = self.d.features(demos.observations, s_next=demos.next_observations)

    # -- step 2 ---------------------------------------------------------------------------------
    def update_models(self, batch: Batch) -> dict:
        p = self.p
        x_learner = self.d.features(batch.flat("obs"), s_next=batch.flat("next_obs"))
        st = train_classifier(self.d, self.d_opt, self.x_expert, x_learner, p.disc_updates, p.disc_batch,
                              p.gp_coef, self.ctx.rng)
        return disc_metrics(st)

    # -- step 3 ---------------------------------------------------------------------------------
    def reward(self, batch: Batch) -> np.ndarray:
        return batch_reward(self.d.logits(batch.flat("obs"), s_next=batch.flat("next_obs")), self.p.reward_form,
                            batch)

    def optimizers(self) -> list:
        return [(self.d_opt, self.p.disc_lr)]

    # -- state ----------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"d": self.d.state_dict(), "d_opt": self.d_opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.d.load_state_dict(state["d"])
        self.d_opt.load_state_dict(state["d_opt"])


__all__ = ["GAIfO", "GAIfOParams"]
