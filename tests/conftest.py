import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def strip_times(rows):
    """Metric rows without the wall-clock columns (which differ between identical runs)."""
    return [{k: v for k, v in r.items() if not k.endswith("_time")} for r in rows]


def same_rows(a, b):
    a, b = strip_times(a), strip_times(b)
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and np.isnan(va):
                assert isinstance(vb, float) and np.isnan(vb), k
            else:
                assert va == vb, (k, va, vb)


# -- the one "fast" configuration of the tests and the throughput bench -----------------------------

def tiny_config(algo: str = "rl", task: str = "hopper", mismatch: str = "none", iterations: int = 3,
                eval_every: int = 0, seed: int = 0, n_envs: int = 2, n_steps: int = 64, **kw):
    """A :class:`ailo.trainer.TrainConfig` of a few tiny iterations: 2 envs x 64 steps, 1 epoch."""
    from ailo.ppo import PPOConfig
    from ailo.trainer import TrainConfig

    ppo = kw.pop("ppo", {})
    return TrainConfig(task=task, mismatch=mismatch, algo=algo, steps=iterations * n_envs * n_steps, seed=seed,
                       eval_every=eval_every, eval_episodes=1, final_eval_episodes=1,
                       ppo=PPOConfig(**{"n_envs": n_envs, "n_steps": n_steps, "minibatch": 64, "epochs": 1, **ppo}),
                       **kw)


_SYNTHETIC: dict = {}


def synthetic_hopper(n: int = 50, seed: int = 0, red_epochs: int = 200):
    """Hopper "demonstrations" from small random actions, and a RED fit on them (cached per process)."""
    key = (n, seed, red_epochs)
    if key not in _SYNTHETIC:
        from ailo.demos import Demos
        from ailo.red import REDConfig, pretrain_red
        from ailo.tasks import make_env

        rng = np.random.default_rng(seed)
        env = make_env("hopper")
        obs, _ = env.reset(seed=seed)
        s, s2 = [], []
        while len(s) < n:
            nxt, _, term, _, _ = env.step(rng.uniform(-0.5, 0.5, 3))
            s.append(obs)
            s2.append(nxt)
            obs = env.reset()[0] if term else nxt
        demos = Demos(np.array(s, np.float32), np.array(s2, np.float32), "hopper", "Hopper-v5", "none", 3000.0, 1.0,
                      1, seed)
        _SYNTHETIC[key] = (demos, pretrain_red(demos, REDConfig(epochs=red_epochs, folds=2, ensemble=2, seed=seed)))
    return _SYNTHETIC[key]
