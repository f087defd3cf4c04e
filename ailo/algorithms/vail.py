"""VAIL: Variational Adversarial Imitation Learning (Peng, Kanazawa, Toyer, Abbeel, Levine; 2018).

A state-only discriminator regularized by a variational discriminator bottleneck (VDB). An encoder
maps a state to a Gaussian latent, ``q(z|s) = N(mu(s), diag sigma(s)^2)``, and the discriminator
sees only ``z``: ``D(z) = sigmoid(w^T z + b)``. The mutual information between states and ``z`` is
bounded by an information constraint ``I_c`` on the KL to the prior ``r(z) = N(0, I)``::

    (V1)  min_{D,q} max_{beta >= 0}   E_{s~rho_e}[ E_{z~q(z|s)} -log D(z) ]
                                    + E_{s~rho_pi}[ E_{z~q(z|s)} -log(1 - D(z)) ]
                                    + beta ( E_{s~(rho_e + rho_pi)/2}[ KL(q(z|s) || r(z)) ] - I_c )

    (V2)  beta <- max(0, beta + beta_lr * ( E[KL(q(z|s) || r(z))] - I_c ))        (dual ascent)

    (V3)  r_t = reward_form(logit D(mu(s_{t+1})))                                  (deterministic)

Per iteration, on the shared loop:

1. roll out ``pi`` in the l-MDP (the trainer);
2. :meth:`VAIL.update_models`: ``disc_updates`` Adam steps on (V1) with ``beta`` fixed within a step,
   expert states (every ``s`` and ``s'`` of the demonstrations) labelled 1 and the learner's
   states ``s'`` of the batch labelled 0, ``z`` sampled by reparameterization
   (``z = mu + sigma * eps``, ``eps`` from the run's torch generator), the R1 gradient penalty on the
   expert states (taken through the same sampled logit). After each step, (V2);
3. :meth:`VAIL.reward`: (V3), the logit of the encoder's mean, so the reward is deterministic;
4. the shared MaxEnt PPO on ``r_t - alpha log pi(a_t|s_t)``.

Choices (the VDB paper leaves them to the implementation): latent size 8; ``beta`` starts at 0
and moves with ``beta_lr = 1e-5`` (the VDB paper's step size) once per discriminator step;
the KL term averages the expert and learner minibatches equally (the mixture in (V1)). The
reward is on the state *reached*, ``s_{t+1}``, so the transition into a fallen (terminal) state is
the one that scores low; the learner's class therefore holds the batch's ``next_obs``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import nn

from ailo.algorithms.adversarial import Adversarial, DiscParams, disc_metrics
from ailo.config import setting
from ailo.nets import RunningNorm
from ailo.rewards import Discriminator
from ailo.rollout import Batch

LOG_STD_MIN, LOG_STD_MAX = -10.0, 2.0


@dataclass
class VAILParams(DiscParams):
    """Hyperparameters of VAIL: the shared discriminator family plus the bottleneck."""

    latent_dim: int = setting(8, "Size of the bottleneck latent z.", min=1)
    info_constraint: float = setting(0.2, "I_c: the bound on E[KL(q(z|s) || N(0, I))] in nats (tuned: 0.2 against "
                                          "the VDB paper's 0.5).", min=0.0)
    beta_init: float = setting(0.0, "Initial Lagrange multiplier of the information constraint.", min=0.0)
    beta_lr: float = setting(1e-5, "Dual step size on beta (V2), applied after every discriminator step.", min=0.0)


def gaussian_kl(mu: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """``KL(N(mu, diag exp(log_std)^2) || N(0, I))`` per row."""
    return 0.5 * (mu.pow(2) + (2 * log_std).exp() - 1.0 - 2 * log_std).sum(-1)


class VariationalDiscriminator(nn.Module):
    """``D(s)`` through a stochastic bottleneck: encoder ``s -> (mu, log sigma)``, logit ``w^T z + b``.

    The encoder is the shared :class:`ailo.rewards.Discriminator` MLP on ``s`` with ``2 * latent_dim``
    outputs, so it sees states through the same fixed normalizer and architecture as every other
    reward net. Calling the module gives the deterministic logit (of ``z = mu``).
    """

    def __init__(self, obs_dim: int, norm: RunningNorm, latent_dim: int = 8, hidden: Sequence[int] = (128, 128, 128)):
        super().__init__()
        self.latent_dim = latent_dim
        self.encoder = Discriminator(obs_dim, 1, norm, use_state=True, hidden=hidden, out_dim=2 * latent_dim)
        self.head = nn.Linear(latent_dim, 1)

    def features(self, s) -> torch.Tensor:
        return self.encoder.features(s)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, log_std = self.encoder(x).chunk(2, dim=-1)
        return mu, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def kl(self, x: torch.Tensor) -> torch.Tensor:
        return gaussian_kl(*self.encode(x))

    def sample_logit(self, x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        """Logit of one reparameterized sample ``z = mu + sigma * eps``, ``eps ~ N(0, I)`` from ``gen``."""
        mu, log_std = self.encode(x)
        eps = torch.randn(mu.shape, generator=gen, dtype=mu.dtype)
        return self.head(mu + log_std.exp() * eps).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mu, _ = self.encode(x)
        return self.head(mu).squeeze(-1)

    def logits(self, s) -> np.ndarray:
        with torch.no_grad():
            return self(self.features(s)).double().numpy()


class VAIL(Adversarial):
    name = "vail"
    Params = VAILParams
    state = ("d", "d_opt", "beta")

    def build(self) -> None:
        p = self.p
        self.d = VariationalDiscriminator(self.obs_dim, self.norm, p.latent_dim, p.disc_hidden)
        self.d_opt = self.adam(self.d, p.disc_lr)
        self.beta = float(p.beta_init)
        self.x_expert = self.d.features(self.expert_states())

    # -- step 2: (V1) and (V2) ------------------------------------------------------------------
    def update_models(self, batch: Batch) -> dict:
        p, gen = self.p, self.ctx.torch_gen
        kls: list[float] = []
        betas: list[float] = []

        def bottleneck(x_real: torch.Tensor, x_fake: torch.Tensor) -> torch.Tensor:
            kl = 0.5 * (self.d.kl(x_real).mean() + self.d.kl(x_fake).mean())
            loss = self.beta * kl
            betas.append(self.beta)
            kls.append(float(kl.detach()))
            self.beta = max(0.0, self.beta + p.beta_lr * (kls[-1] - p.info_constraint))
            return loss

        st = self.fit(self.d, self.d_opt, self.x_expert, self.d.features(batch.flat("next_obs")),
                      logit_fn=lambda x: self.d.sample_logit(x, gen), extra_loss=bottleneck)
        return {**disc_metrics(st), "vail_kl": float(np.mean(kls)), "vail_beta": self.beta,
                "vail_bottleneck_loss": float(np.mean(np.multiply(betas, kls)))}

    # -- step 3: (V3) ---------------------------------------------------------------------------
    def reward(self, batch: Batch) -> np.ndarray:
        return self.reward_from(self.d.logits(batch.flat("next_obs")), batch)


__all__ = ["VAIL", "VAILParams", "VariationalDiscriminator", "gaussian_kl"]
