import time

import numpy as np
import pytest

from ailo.nets import GaussianPolicy, RunningNorm
from ailo.rollout import collect, gae
from ailo.vec_env import VecEnv, eval_env_seed, train_env_seed


def test_gae_matches_hand_computation():
    gamma, lam = 0.9, 0.8
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [1.0], [1.5]])
    v_next = np.array([[1.0], [1.5], [2.0]])
    term = np.zeros((3, 1), dtype=bool)
    done = np.zeros((3, 1), dtype=bool)
    adv, ret = gae(r, v, v_next, term, done, gamma, lam)
    d2 = 3 + 0.9 * 2.0 - 1.5
    d1 = 2 + 0.9 * 1.5 - 1.0
    d0 = 1 + 0.9 * 1.0 - 0.5
    a2 = d2
    a1 = d1 + gamma * lam * a2
    a0 = d0 + gamma * lam * a1
    np.testing.assert_allclose(adv[:, 0], [a0, a1, a2])
    np.testing.assert_allclose(ret, adv + v)


def test_truncation_bootstraps_and_termination_does_not():
    gamma, lam = 0.99, 0.95
    r = np.zeros((2, 2))
    v = np.array([[1.0, 1.0], [2.0, 2.0]])
    v_next = np.array([[5.0, 5.0], [7.0, 7.0]])
    term = np.array([[True, False], [False, False]])
    trunc = np.array([[False, True], [False, False]])
    adv, _ = gae(r, v, v_next, term, term | trunc, gamma, lam)
    assert adv[0, 0] == pytest.approx(-1.0)                 # terminal: no bootstrap, nothing flows back
    assert adv[0, 1] == pytest.approx(gamma * 5.0 - 1.0)    # time limit: bootstrap from V(s'), nothing flows back


def test_pairs_never_span_an_episode_boundary():
    vec = VecEnv("hopper", "none", 3, seed=0)
    vec.reset()
    pol = GaussianPolicy(11, 3, log_std_init=0.5)
    batch = collect(vec, pol, RunningNorm(11).normalize, 300, np.random.default_rng(0))
    done = batch.done
    assert done.sum() >= 3                          # random Hopper falls quickly: there are boundaries
    for t in range(batch.n_steps - 1):
        for i in range(batch.n_envs):
            if done[t, i]:
                # the successor of the final state is a fresh reset state, not next_obs
                assert not np.allclose(batch.next_obs[t, i], batch.obs[t + 1, i])
                assert abs(batch.obs[t + 1, i, 0] - 1.25) < 0.01   # reset height of the torso
            else:
                np.testing.assert_array_equal(batch.next_obs[t, i], batch.obs[t + 1, i])


def test_time_limit_truncates_and_is_not_termination():
    vec = VecEnv("grid", "nodiag", 2, seed=0)
    vec.reset()

    class Stay:
        applied_differs = False

        def applied_np(self, raw):
            return raw

        def act_np(self, obs, rng):
            return np.full((len(obs), 1), 6), np.zeros(len(obs))  # SW: never reaches the goal

    batch = collect(vec, Stay(), lambda o: o, vec.max_steps, np.random.default_rng(0))
    assert batch.truncated[-1].all() and not batch.terminated.any()
    assert batch.episodes == [(0.0, vec.max_steps)] * 2


def test_train_and_eval_seeds_are_disjoint():
    train = {train_env_seed(s, i) for s in range(5) for i in range(16)}
    ev = {eval_env_seed(s, k) for s in range(5) for k in range(50)}
    assert not train & ev


def test_vec_env_state_round_trip_is_exact():
    a = VecEnv("hopper", "heavy", 2, seed=3)
    a.reset()
    act = np.full((2, 3), 0.3)
    for _ in range(5):
        a.step(act)
    state = a.state_dict()
    ref = [a.step(act)[0] for _ in range(5)]
    b = VecEnv("hopper", "heavy", 2, seed=99)
    b.reset()
    b.load_state_dict(state)
    for r in ref:
        np.testing.assert_array_equal(b.step(act)[0], r)


def test_parallel_vec_env_gives_the_same_rollout_and_state():
    from ailo.vec_env import make_vec_env

    pol = GaussianPolicy(11, 3, log_std_init=0.5)
    norm = RunningNorm(11).normalize
    one = make_vec_env("hopper", "drag", 4, seed=5, workers=1)
    two = make_vec_env("hopper", "drag", 4, seed=5, workers=2)
    try:
        one.reset()
        two.reset()
        a = collect(one, pol, norm, 150, np.random.default_rng(0))
        b = collect(two, pol, norm, 150, np.random.default_rng(0))
        for name in ("obs", "next_obs", "act", "env_reward", "terminated", "truncated"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.episodes == b.episodes
        state = two.state_dict()
        one.load_state_dict(state)                     # checkpoints are interchangeable
        c = collect(one, pol, norm, 20, np.random.default_rng(1))
        d = collect(two, pol, norm, 20, np.random.default_rng(1))
        np.testing.assert_array_equal(c.next_obs, d.next_obs)
        time.sleep(0.05)                               # past the polling window: the worker blocks, then wakes
        np.testing.assert_array_equal(one.step(c.act[-1])[0], two.step(d.act[-1])[0])
    finally:
        one.close()
        two.close()


def test_only_survives_flags_standing_still_not_hopping_or_falling():
    from ailo.evaluation import only_survives

    assert only_survives(forward=5.0, ret=1000.0, length=1000, max_steps=1000)          # stands for the whole episode
    assert not only_survives(forward=2300.0, ret=3300.0, length=1000, max_steps=1000)   # hops
    assert not only_survives(forward=-3.0, ret=3.0, length=7, max_steps=1000)           # falls at once
    assert only_survives(forward=20.0, ret=600.0, length=600, max_steps=1000)           # survives most of it in place
    assert not only_survives(forward=None, ret=1000.0)                                  # the task reports no progress


def test_evaluation_of_a_zero_action_hopper_is_not_flagged_as_standing():
    """A zero-action Hopper falls within ~110-180 steps: no forward progress, and no survival either."""
    import numpy as np

    from ailo.evaluation import Evaluator

    class Zero:
        def act_np(self, obs, rng):
            return np.zeros((len(obs), 3)), None

        def applied_np(self, raw):
            return raw

    ev = Evaluator("hopper", "none", 2, seed=0)
    try:
        res = ev.run(Zero(), lambda o: o)
    finally:
        ev.close()
    assert res.max_steps == 1000
    assert (res.lengths < 500).all() and not res.standing
