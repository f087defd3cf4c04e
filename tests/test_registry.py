"""ailo's l-MDPs in the Gymnasium registry: reachable by id with the mismatch as a keyword, valid by
Gymnasium's own env checker, and trainable by a third-party library (Stable-Baselines3)."""

import gymnasium as gym
import numpy as np
import pytest

import ailo  # noqa: F401  (registers the ids)
from ailo.registration import IDS


def test_every_task_has_an_id():
    for env_id in IDS:
        assert env_id in gym.registry


def test_mismatch_keyword_changes_the_physics():
    plain = gym.make("ailo/Hopper-v5")
    heavy = gym.make("ailo/Hopper-v5", mismatch="heavy:2")
    light = gym.make("ailo/Hopper-v5", mismatch="light")
    m0 = plain.unwrapped.model
    assert heavy.unwrapped.model.body_mass.sum() == pytest.approx(2 * m0.body_mass.sum())
    assert light.unwrapped.model.opt.gravity[2] == pytest.approx(0.5 * m0.opt.gravity[2])
    # same observation and action spaces as Gymnasium's own Hopper
    ref = gym.make("Hopper-v5")
    assert heavy.observation_space.shape == ref.observation_space.shape
    assert heavy.action_space == ref.action_space
    # a time limit of the task's episode length
    assert heavy.spec.max_episode_steps == 1000
    for env in (plain, heavy, light, ref):
        env.close()


def test_physics_differ_on_the_same_actions():
    plain = gym.make("ailo/Hopper-v5")
    heavy = gym.make("ailo/Hopper-v5", mismatch="heavy")
    o1, _ = plain.reset(seed=3)
    o2, _ = heavy.reset(seed=3)
    np.testing.assert_allclose(o1, o2)
    a = np.full(3, 0.5, dtype=np.float32)
    for _ in range(10):
        o1, *_ = plain.step(a)
        o2, *_ = heavy.step(a)
    assert np.abs(o1 - o2).max() > 1e-3


def test_bad_mismatch_is_refused_by_make():
    with pytest.raises(ValueError, match="mismatch"):
        gym.make("ailo/Hopper-v5", mismatch="heavvy")


def test_passes_gymnasium_env_checker():
    from gymnasium.utils.env_checker import check_env

    for env_id, kw in (("ailo/Hopper-v5", {"mismatch": "heavy:2"}), ("ailo/GridWorld-v0", {"mismatch": "nodiag"})):
        env = gym.make(env_id, **kw)
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


def test_stable_baselines3_trains_on_an_ailo_id():
    sb3 = pytest.importorskip("stable_baselines3")
    import torch

    torch.set_num_threads(1)
    env = gym.make("ailo/Hopper-v5", mismatch="drag:3")
    model = sb3.PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, verbose=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(env.action_space.dtype))
    env.close()
