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
   R1 gradient penalty on the expert transitions (the regularizer shared with AILO);
3. :meth:`GAIfO.reward`: ``r_t = reward_form(logit D(s_t, s_t'))`` (``gail``: ``-log(1 - D)``);
4. the policy step: the shared MaxEnt PPO on ``r_t - alpha log pi(a_t|s_t)`` (Torabi uses TRPO;
   every method here shares one policy optimizer so comparisons differ only in the algorithm).

States enter ``D`` through the demonstrations' fixed normalizer (:meth:`ailo.demos.Demos.state_normalizer`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ailo.algorithms.adversarial import Adversarial, DiscParams, disc_metrics
from ailo.config import setting
from ailo.rollout import Batch


@dataclass
class GAIfOParams(DiscParams):
    """Hyperparameters of GAIfO: only the discriminator's. Its R1 weight was tuned on the tuning
    seeds, as each baseline's own knob was (results/README.md)."""

    gp_coef: float = setting(1.0, "Weight of the R1 gradient penalty on the expert transitions (tuned: 1 "
                                  "against the family's 10).", min=0.0)


class GAIfO(Adversarial):
    name = "gaifo"
    Params = GAIfOParams
    state = ("d", "d_opt")

    def build(self) -> None:
        self.d = self.discriminator(use_next_state=True)
        self.d_opt = self.adam(self.d, self.p.disc_lr)
        self.x_expert = self.d.features(self.demos.observations, s_next=self.demos.next_observations)

    def update_models(self, batch: Batch) -> dict:          # step 2
        x_learner = self.d.features(batch.flat("obs"), s_next=batch.flat("next_obs"))
        return disc_metrics(self.fit(self.d, self.d_opt, self.x_expert, x_learner))

    def reward(self, batch: Batch) -> np.ndarray:          # step 3
        return self.reward_from(self.d.logits(batch.flat("obs"), s_next=batch.flat("next_obs")), batch)


__all__ = ["GAIfO", "GAIfOParams"]
