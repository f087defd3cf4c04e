"""Saved policies: weights in safetensors plus a JSON of settings and normalizer statistics.

A policy folder holds ``policy.safetensors`` and ``policy.json`` (see :mod:`ailo.checkpoint`);
nothing is pickled. :func:`load_policy` rebuilds the network and the frozen normalizer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ailo.checkpoint import load_state, save_state
from ailo.errors import AiloError
from ailo.nets import CategoricalPolicy, GaussianPolicy, Policy, RunningNorm, SquashedGaussianPolicy

POLICY_CLASSES = {"tanh": SquashedGaussianPolicy, "gaussian": GaussianPolicy}


@dataclass
class LoadedPolicy:
    policy: Policy
    obs_norm: RunningNorm | None
    meta: dict

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return self.obs_norm.normalize(obs) if self.obs_norm is not None else obs

    def check_obs_dim(self, obs_dim: int, where: str, task: str) -> None:
        """Fail unless this policy reads observations of width ``obs_dim`` (those of ``task``)."""
        if obs_dim != self.policy.obs_dim:
            raise AiloError(f"policy {where} expects obs_dim {self.policy.obs_dim} but task {task} has {obs_dim}: "
                            f"pass the task it was trained on, or re-train it with this version")


def save_policy(folder: str | Path, policy: Policy, obs_norm: RunningNorm | None, meta: dict) -> None:
    spec = {
        "discrete": policy.discrete,
        "kind": policy.kind,
        "obs_dim": policy.obs_dim,
        "act_dim": getattr(policy, "n_actions", policy.act_dim),
        "hidden": [m.out_features for m in policy.body if hasattr(m, "out_features")][:-1],
    }
    if not policy.discrete:
        spec["low"], spec["high"] = [float(v) for v in policy.low], [float(v) for v in policy.high]
    state = {"spec": spec, "meta": meta, "weights": policy.state_dict(),
             "obs_norm": obs_norm.state_dict() if obs_norm is not None else None}
    save_state(folder, "policy", state, kind="policy")


def load_policy(folder: str | Path) -> LoadedPolicy:
    folder = Path(folder)
    if not folder.is_dir():
        raise AiloError(f"policy folder {folder} does not exist: pass the --out folder of `ailo train-expert` "
                        f"or `ailo train`")
    state = load_state(folder, "policy", kind="policy")
    try:
        spec = state["spec"]
        kind = spec.get("kind", "categorical" if spec["discrete"] else "gaussian")
        obs_dim, act_dim, hidden = int(spec["obs_dim"]), int(spec["act_dim"]), tuple(spec["hidden"])
        if kind == "categorical":
            policy = CategoricalPolicy(obs_dim, act_dim, hidden)
        elif kind in POLICY_CLASSES:
            policy = POLICY_CLASSES[kind](obs_dim, act_dim, hidden, low=spec.get("low"), high=spec.get("high"))
        else:
            raise KeyError(f"policy kind {kind!r}")
        policy.load_state_dict(state["weights"])
    except (KeyError, RuntimeError, TypeError, ValueError) as e:
        raise AiloError(f"{folder}: the saved policy does not match this ailo's networks "
                        f"({str(e).splitlines()[0][:80]}): re-train it with this version") from None
    policy.sync_numpy()
    norm = None
    if state.get("obs_norm") is not None:
        norm = RunningNorm(policy.obs_dim)
        norm.load_state_dict(state["obs_norm"])
    return LoadedPolicy(policy, norm, state.get("meta", {}))
