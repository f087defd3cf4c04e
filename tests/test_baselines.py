"""The four baselines (gaifo, vail, bco, i2l): their models on toy data, and end to end through the trainer."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from ailo.algorithms import Context, get_algorithm
from ailo.algorithms.bco import BCO, BCOParams
from ailo.algorithms.gaifo import GAIfO, GAIfOParams
from ailo.algorithms.i2l import I2L, I2LParams, PriorityBuffer, split_trajectories
from ailo.algorithms.vail import VAIL, VAILParams, gaussian_kl
from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.gridworld import DiagonalExpert
from ailo.nets import GaussianPolicy
from ailo.ppo import MaxEntPPO, PPOConfig
from ailo.rollout import Batch, collect
from ailo.vec_env import VecEnv
from ailo.trainer import Trainer
from conftest import same_rows, tiny_config

ALGOS = ("gaifo", "vail", "bco", "i2l")


# -- toy fixtures ------------------------------------------------------------------------------------
def toy_demos(s, s_next, task="toy"):
    return Demos(np.asarray(s, np.float32), np.asarray(s_next, np.float32), task, task, "none", 1.0, 0.0, 1, 0)


def toy_ctx(demos, obs_dim, act_space=None, seed=0):
    act_space = act_space or gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), dtype=np.float64)
    torch.manual_seed(seed)
    ppo = MaxEntPPO(obs_space, act_space, PPOConfig(n_envs=1, n_steps=64, minibatch=64))
    return Context(ppo, obs_space, act_space, np.random.default_rng(seed), torch.Generator().manual_seed(seed), demos)


def toy_batch(obs, act, next_obs, done=None):
    """A Batch from ``(T, N, ...)`` arrays."""
    T, N = obs.shape[:2]
    done = np.zeros((T, N), dtype=bool) if done is None else done
    return Batch(obs, next_obs, act, act, np.zeros((T, N)), np.zeros((T, N)), np.zeros((T, N)), done,
                 np.zeros((T, N), dtype=bool))


def mean_reward(algo, obs, act, next_obs):
    return float(algo.reward(toy_batch(obs[:, None], act[:, None], next_obs[:, None])).mean())


# -- GAIfO ----------------------------------------------------------------------------------------------
def test_gaifo_discriminator_separates_expert_transitions_from_the_learners():
    # same states, different dynamics: only D(s, s') (not D(s)) can tell them apart
    rng = np.random.default_rng(0)
    s_e = rng.normal(size=(50, 3))
    algo = GAIfO(toy_ctx(toy_demos(s_e, s_e + 0.5), 3), GAIfOParams(disc_lr=1e-3))
    s = rng.normal(size=(128, 3))
    a = rng.normal(size=(128, 2))
    batch = toy_batch(s[:, None], a[:, None], (s - 0.5)[:, None])
    before = mean_reward(algo, s, a, s + 0.5) - mean_reward(algo, s, a, s - 0.5)
    rows = [algo.update_models(batch) for _ in range(30)]
    assert rows[-1]["disc_loss"] < rows[0]["disc_loss"] - 0.3
    assert rows[-1]["disc_acc_expert"] > 0.9 and rows[-1]["disc_acc_learner"] > 0.9
    after = mean_reward(algo, s, a, s + 0.5) - mean_reward(algo, s, a, s - 0.5)
    assert after > before + 0.5                         # expert-like transitions earn more


# -- VAIL -----------------------------------------------------------------------------------------------
def test_gaussian_kl_matches_torch():
    mu, log_std = torch.randn(5, 8), 0.3 * torch.randn(5, 8)
    q = torch.distributions.Normal(mu, log_std.exp())
    p = torch.distributions.Normal(torch.zeros(5, 8), torch.ones(5, 8))
    torch.testing.assert_close(gaussian_kl(mu, log_std), torch.distributions.kl_divergence(q, p).sum(-1))


def _vail(params, seed=0):
    rng = np.random.default_rng(seed)
    s_e = rng.normal(1.0, 0.3, size=(50, 3))
    algo = VAIL(toy_ctx(toy_demos(s_e, s_e), 3, seed=seed), params)
    s = rng.normal(-1.0, 0.3, size=(128, 3))
    return algo, toy_batch(s[:, None], np.zeros((128, 1, 2)), s[:, None]), s_e, s


def test_vail_discriminator_separates_expert_states_from_random_ones():
    algo, batch, s_e, s = _vail(VAILParams(disc_lr=1e-3, beta_init=0.1, beta_lr=0.0))
    rows = [algo.update_models(batch) for _ in range(30)]
    assert rows[-1]["disc_loss"] < rows[0]["disc_loss"] - 0.3
    assert rows[-1]["disc_acc_expert"] > 0.9 and rows[-1]["disc_acc_learner"] > 0.9
    a = np.zeros((len(s), 2))
    assert mean_reward(algo, s_e, a[:50], s_e) > mean_reward(algo, s, a, s) + 0.5


def test_vail_beta_rises_when_kl_exceeds_the_constraint_and_falls_below_it():
    up, batch, _, _ = _vail(VAILParams(info_constraint=0.0, beta_init=0.5, beta_lr=1e-3))
    m = up.update_models(batch)
    assert m["vail_kl"] > 0.0 and m["vail_beta"] > 0.5
    down, batch, _, _ = _vail(VAILParams(info_constraint=1e3, beta_init=0.5, beta_lr=1e-5))
    m = down.update_models(batch)
    assert m["vail_kl"] < 1e3 and m["vail_beta"] < 0.5
    assert down.state_dict()["beta"] == m["vail_beta"]
    # the step is exactly (V2): beta + beta_lr * (KL - I_c), summed over the discriminator steps
    assert m["vail_beta"] == pytest.approx(0.5 + 1e-5 * 5 * (m["vail_kl"] - 1e3), rel=1e-9)
    # never below zero
    zero, batch, _, _ = _vail(VAILParams(info_constraint=1e3, beta_init=0.01, beta_lr=1.0))
    assert zero.update_models(batch)["vail_beta"] == 0.0


def test_vail_bottleneck_squeezes_the_kl():
    free, batch, _, _ = _vail(VAILParams(disc_lr=1e-3, beta_init=0.0, beta_lr=0.0))
    tight, _, _, _ = _vail(VAILParams(disc_lr=1e-3, beta_init=1.0, beta_lr=0.0))
    for _ in range(30):
        kl_free, kl_tight = free.update_models(batch)["vail_kl"], tight.update_models(batch)["vail_kl"]
    assert kl_tight < 0.5 * kl_free


# -- BCO ------------------------------------------------------------------------------------------------
def _linear_system(seed=0):
    rng = np.random.default_rng(seed)
    A = 0.5 * rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    K = 0.4 * rng.normal(size=(2, 4))                   # the "expert": a = clip(K s)
    return rng, A, B, K


def test_bco_inverse_model_recovers_actions_of_a_linear_system():
    rng, A, B, K = _linear_system()
    s_e = rng.normal(size=(100, 4))
    a_e = np.clip(s_e @ K.T, -1, 1)
    algo = BCO(toy_ctx(toy_demos(s_e, s_e @ A.T + a_e @ B.T), 4),
               BCOParams(inverse_updates=300, inverse_lr=3e-3, bc_updates=300))
    for _ in range(2):                                  # two rounds of (random-action) interaction
        s = rng.normal(size=(512, 2, 4))
        a = rng.uniform(-1, 1, size=(512, 2, 2))
        m = algo.update_models(toy_batch(s, a, s @ A.T + a @ B.T))
    assert m["buffer_transitions"] == 2 * 1024
    assert m["inverse_error_fresh"] < 0.02              # held out: this round's batch before fitting
    s = rng.normal(size=(500, 4))
    a = rng.uniform(-1, 1, size=(500, 2))
    err = np.mean((algo.g.predict(s, s @ A.T + a @ B.T) - a) ** 2)
    assert err < 0.01 * np.var(a) * 3                   # var(U(-1, 1)) = 1/3: under 1% unexplained
    # the inferred expert actions, cloned into the policy, reproduce the expert's
    np.testing.assert_allclose(algo.infer_expert_actions(), a_e, atol=0.15)
    algo.update_policy(toy_batch(s[:, None], a[:, None], s[:, None]), np.zeros((500, 1)))
    ppo = algo.ctx.ppo
    assert np.mean((ppo.mean_action(s_e) - a_e) ** 2) < 0.02
    assert ppo.obs_norm.count == 500                    # BCO updated the learner's normalizer itself


def test_bco_buffer_is_fifo_at_capacity():
    rng, A, B, _ = _linear_system()
    s_e = rng.normal(size=(10, 4))
    algo = BCO(toy_ctx(toy_demos(s_e, s_e), 4), BCOParams(buffer_capacity=100, inverse_updates=1))
    for k in range(3):
        s = np.full((30, 2, 4), float(k))
        algo.update_models(toy_batch(s, np.zeros((30, 2, 2)), s))
    assert len(algo.buf_s) == 100
    assert (algo.buf_s[:40] == 1.0).all() and (algo.buf_s[40:] == 2.0).all()


# -- I2L ------------------------------------------------------------------------------------------------
def _traj(value, length):
    x = np.full((length, 1), float(value))
    return {"obs": x, "act": x.copy(), "next_obs": x.copy()}


def _mean_obs(trajs):
    return np.array([t["obs"].mean() for t in trajs])


def test_priority_buffer_keeps_the_top_k_by_score():
    buf = PriorityBuffer(k=2, capacity=1000)
    buf.update([_traj(v, 5) for v in (1.0, 3.0, 2.0)], _mean_obs)
    assert sorted(buf.scores) == [2.0, 3.0]
    buf.update([_traj(2.5, 5), _traj(0.5, 5)], _mean_obs)
    assert list(buf.scores) == [3.0, 2.5]
    # re-scored with a new critic, the kept trajectories compete again with the new ones
    new_scores = buf.update([_traj(1.0, 5)], lambda ts: -_mean_obs(ts))
    assert list(new_scores) == [-1.0]
    assert list(buf.scores) == [-1.0, -2.5]
    # ties: the older trajectory stays
    tie = PriorityBuffer(k=1, capacity=1000)
    tie.update([_traj(1.0, 3)], _mean_obs)
    tie.update([_traj(1.0, 4)], _mean_obs)
    assert len(tie.trajs[0]["obs"]) == 3


def test_priority_buffer_respects_capacity_but_keeps_the_best():
    buf = PriorityBuffer(k=5, capacity=10)
    buf.update([_traj(3.0, 6), _traj(2.0, 6), _traj(1.0, 3)], _mean_obs)
    assert list(buf.scores) == [3.0] and buf.transitions == 6
    big = PriorityBuffer(k=5, capacity=10)
    big.update([_traj(3.0, 50)], _mean_obs)
    assert len(big) == 1


def test_priority_buffer_state_round_trips():
    buf = PriorityBuffer(k=3, capacity=100)
    buf.update([_traj(v, n) for v, n in ((1.0, 2), (2.0, 4), (3.0, 3))], _mean_obs)
    other = PriorityBuffer(k=3, capacity=100)
    other.load_state_dict(buf.state_dict())
    assert [len(t["obs"]) for t in other.trajs] == [3, 4, 2]
    np.testing.assert_array_equal(other.states(), buf.states())
    empty = PriorityBuffer(k=3, capacity=100)
    empty.load_state_dict(PriorityBuffer(3, 100).state_dict())
    assert len(empty) == 0


def test_trajectories_are_whole_episodes_carried_across_rollout_boundaries():
    T, N = 7, 2
    obs = np.arange(T * N, dtype=np.float64).reshape(T, N, 1)
    done = np.zeros((T, N), dtype=bool)
    done[2, 0] = done[6, 0] = True
    done[0, 1] = True
    trajs, carry = split_trajectories(toy_batch(obs, obs.copy(), obs + 0.5, done))
    assert [len(t["obs"]) for t in trajs] == [3, 4, 1]          # env 1's last 6 steps are still running
    np.testing.assert_array_equal(trajs[1]["obs"][:, 0], obs[3:7, 0, 0])
    assert carry[0] is None and len(carry[1]["obs"]) == 6
    # the next rollout: env 1's episode ends at its step 2 and enters whole (6 + 3 steps)
    obs2 = obs + 100
    done2 = np.zeros((T, N), dtype=bool)
    done2[2, 1] = True
    trajs2, carry2 = split_trajectories(toy_batch(obs2, obs2.copy(), obs2 + 0.5, done2), carry)
    assert [len(t["obs"]) for t in trajs2] == [9]
    np.testing.assert_array_equal(trajs2[0]["obs"][:, 0], np.concatenate([obs[1:, 1, 0], obs2[:3, 1, 0]]))
    np.testing.assert_array_equal(trajs2[0]["next_obs"][-1], obs2[2, 1] + 0.5)
    assert len(carry2[0]["obs"]) == 7 and len(carry2[1]["obs"]) == 4


def _i2l(**kw):
    rng = np.random.default_rng(0)
    s_e = rng.normal(1.0, 0.2, size=(50, 3))
    return rng, I2L(toy_ctx(toy_demos(s_e, s_e), 3), I2LParams(critic_lr=1e-3, disc_lr=1e-3, **kw))


def test_i2l_wasserstein_critic_separates_expert_states_from_far_ones():
    rng, algo = _i2l()
    far = algo.critic.features(rng.normal(-1.0, 0.2, size=(100, 3)))
    rows = [algo.train_critic(algo.x_expert, far) for _ in range(30)]
    assert rows[0]["critic_wasserstein"] < 0.5 < 2.0 < rows[-1]["critic_wasserstein"]
    assert rows[-1]["critic_loss"] < rows[0]["critic_loss"] - 1.0
    w_e, w_far = algo.critic.logits(algo.ctx.demos.observations), algo.critic.logits(rng.normal(-1.0, 0.2, (100, 3)))
    assert w_e.mean() > w_far.mean() + 1.0


def test_i2l_clip_critic_sees_raw_states_keeps_its_weights_clipped_and_separates_expert_states():
    """critic-form=clip, the I2L authors' WGAN critic: raw states in, every weight within +-critic-clip
    after each RMSprop step, and still a critic (expert states above far ones)."""
    rng, algo = _i2l(critic_form="clip", critic_clip=0.05, critic_updates=20)
    assert isinstance(algo.critic_opt, torch.optim.RMSprop)
    s = rng.normal(5.0, 3.0, size=(4, 3))
    np.testing.assert_allclose(algo.critic.features(s).numpy(), s, rtol=1e-6)   # not through the demos' normalizer
    def largest():
        return max(float(w.detach().abs().max()) for w in algo.critic.parameters())

    assert largest() <= 0.05 + 1e-7                                             # clamped from the start (float32)
    far = algo.critic.features(rng.normal(-1.0, 0.2, size=(100, 3)))
    rows = [algo.train_critic(algo.x_expert, far) for _ in range(30)]
    assert largest() == pytest.approx(0.05)                                     # within the bound, and it binds
    assert rows[-1]["critic_wasserstein"] > rows[0]["critic_wasserstein"] and rows[-1]["critic_grad_penalty"] == 0.0
    w_e, w_far = algo.critic.logits(algo.ctx.demos.observations), algo.critic.logits(rng.normal(-1.0, 0.2, (100, 3)))
    assert w_e.mean() > w_far.mean()


def test_i2l_critic_settings_of_the_other_form_are_refused():
    with pytest.raises(AiloError, match="critic-gp.*critic-form=gp"):
        I2LParams(critic_form="clip", critic_gp=1.0)
    with pytest.raises(AiloError, match="critic-clip.*critic-form=clip"):
        I2LParams(critic_clip=0.01)
    with pytest.raises(AiloError, match="critic-form"):
        I2LParams(critic_form="spectral")


def test_i2l_buffer_fills_with_the_expert_like_trajectories_and_d_imitates_it():
    rng, algo = _i2l(buffer_trajectories=4)
    T, N = 20, 4
    centre = np.array([1.0, 0.0, -1.0, -2.0])           # env 0 near the expert, the others further away
    done = np.zeros((T, N), dtype=bool)
    done[4::5] = True                                   # four trajectories of 5 steps per env
    rows = []
    for _ in range(25):
        s = centre[None, :, None] + rng.normal(0, 0.2, size=(T, N, 3))
        rows.append(algo.update_models(toy_batch(s, rng.normal(size=(T, N, 2)), s + 0.01, done)))
    assert rows[-1]["buffer_trajectories"] == 4 and rows[-1]["buffer_transitions"] == 20
    near = [abs(t["obs"].mean() - 1.0) < 0.3 for t in algo.buffer.trajs]   # from env 0
    assert sum(near) >= 3
    assert rows[-1]["buffer_score_mean"] > rows[-1]["batch_score_mean"] + 1.0
    # D(s, a) learns buffer (real) vs the batch: the buffer's pairs earn more
    assert rows[-1]["disc_loss"] < rows[0]["disc_loss"]
    x = algo.buffer
    r_buf = mean_reward(algo, x.flat("obs"), x.flat("act"), x.flat("next_obs"))
    s = centre[None, 1:, None] + rng.normal(0, 0.2, size=(20, 3, 3))
    r_far = mean_reward(algo, s.reshape(-1, 3), rng.normal(size=(60, 2)), s.reshape(-1, 3))
    assert r_buf > r_far


# -- end to end through the trainer ---------------------------------------------------------------
FAST = {"bco": {"inverse_updates": 20, "bc_updates": 20}}


def random_demos(task, mismatch="none", n=20):
    """Demonstrations from a few random-policy states (hopper) or the scripted expert (grid)."""
    vec = VecEnv(task, mismatch, 1, seed=123)
    vec.reset()
    if task == "grid":
        policy = DiagonalExpert(vec.observation_space.shape[0] // 2 + 1)
    else:
        policy = GaussianPolicy(vec.observation_space.shape[0], vec.action_space.shape[0])
    b = collect(vec, policy, lambda o: o, n, np.random.default_rng(1))
    vec.close()
    return Demos(b.flat("obs").astype(np.float32), b.flat("next_obs").astype(np.float32), task, task, "none",
                 1.0 if task == "grid" else 100.0, 0.0, 1, 0)


@pytest.fixture(scope="module")
def hopper_demos():
    return random_demos("hopper")


@pytest.fixture(scope="module")
def grid_demos():
    return random_demos("grid", n=5)


def tiny(algo, task="hopper", mismatch="heavy", seed=0, iterations=3, params=None):
    return tiny_config(algo, task=task, mismatch=mismatch, iterations=iterations, eval_every=2, seed=seed,
                       checkpoint_every=0, algo_params=FAST.get(algo, {}) if params is None else params)


def test_registry_has_every_baseline():
    for name, cls in zip(ALGOS, (GAIfO, VAIL, BCO, I2L)):
        assert get_algorithm(name) is cls and cls.name == name and "demos" in cls.requires


@pytest.mark.parametrize("algo", (*ALGOS, "i2l:clip"))
def test_seeded_runs_repeat_exactly_and_resume_after_kill_is_identical(algo, hopper_demos, tmp_path):
    name, _, form = algo.partition(":")                # i2l:clip: the other critic form, RMSprop in the checkpoint

    def config():
        return tiny(name, params={"critic_form": form} if form else None)

    a = Trainer(config(), demos=hopper_demos)
    a.run()
    b = Trainer(config(), demos=hopper_demos)
    b.run()
    same_rows(a.rows, b.rows)
    assert a.rows[-1]["env_steps"] == 3 * 128
    assert np.isfinite(a.rows[-1]["eval_return"])
    first = Trainer(config(), demos=hopper_demos)
    for _ in range(2):
        first.step()
    first.save_checkpoint(tmp_path / "ck")
    del first                                          # "killed"
    second = Trainer(config(), demos=hopper_demos)
    assert second.resume(tmp_path / "ck")
    second.run()
    same_rows(a.rows, second.rows)
    for k, v in a.algo.state_dict().items():
        if isinstance(v, dict) and all(isinstance(t, torch.Tensor) for t in v.values()):   # module weights
            for name, t in v.items():
                assert torch.equal(second.algo.state_dict()[k][name], t), (k, name)
    for k, v in a.ppo.policy.state_dict().items():
        assert torch.equal(second.ppo.policy.state_dict()[k], v)


@pytest.mark.parametrize("algo, n_opts", [("gaifo", 1), ("vail", 1), ("i2l", 2)])
def test_lr_anneal_decays_every_network_of_a_baseline(algo, n_opts, hopper_demos):
    cfg = tiny(algo, iterations=4)
    cfg.algo_params = {**cfg.algo_params, "lr-anneal": True}
    tr = Trainer(cfg, demos=hopper_demos)
    opts = tr.algo.optimizers()
    assert len(opts) == n_opts
    for i in range(3):
        tr.step()
        for opt, lr in opts:
            assert opt.param_groups[0]["lr"] == pytest.approx(lr * (1 - i / 4))


@pytest.mark.parametrize("algo", ALGOS)
def test_runs_on_the_discrete_grid_world(algo, grid_demos):
    tr = Trainer(tiny(algo, task="grid", mismatch="nodiag", iterations=2), demos=grid_demos)
    tr.run()
    assert len(tr.rows) == 2 and 0.0 <= tr.rows[-1]["eval_return"] <= 1.0
    assert np.isfinite([v for v in tr.rows[-1].values() if isinstance(v, float)]).all()


def test_cli_trains_a_baseline(tmp_path):
    from typer.testing import CliRunner

    from ailo.demos import write_demos
    from ailo.cli.main import app

    d = random_demos("grid", n=5)
    write_demos(tmp_path / "grid.h5", d.observations, d.next_observations, task="grid", mismatch="none",
                expert_return_mean=1.0, expert_return_std=0.0, n_rollouts=1, seed=0)
    res = CliRunner().invoke(app, ["train", "--algo", "gaifo", "--task", "grid", "--mismatch", "nodiag",
                                   "--demos", str(tmp_path / "grid.h5"), "--steps", "128", "--n-envs", "2",
                                   "--n-steps", "64", "--minibatch", "64", "--param", "disc-updates=2",
                                   "--final-eval-episodes", "1", "--out", str(tmp_path / "run"), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "run" / "curve.csv").is_file()


def test_reward_forms_rise_with_the_logit_and_have_their_signs():
    from ailo.rewards import REWARD_FORMS, reward_from_logits

    logit = torch.linspace(-6, 6, 25)
    r = {form: reward_from_logits(logit, form) for form in REWARD_FORMS}
    for form, v in r.items():
        assert (v[1:] > v[:-1]).all(), form                # more expert-like, more reward
    assert (r["gail"] > 0).all()                           # -log(1 - D): a bonus for every step survived
    assert (r["logd"] < 0).all()                           # log D: a cost for every step
    torch.testing.assert_close(r["airl"], logit)           # log D - log(1 - D): the sign of the logit
    torch.testing.assert_close(r["gail"] + r["logd"], logit)           # softplus(x) - softplus(-x) = x


def test_absorbing_terminal_steps_are_worth_the_worst_reward_forever():
    rng = np.random.default_rng(0)
    s_e = rng.normal(size=(20, 3))
    algo = GAIfO(toy_ctx(toy_demos(s_e, s_e), 3), GAIfOParams(reward_form="airl", absorbing=True))
    obs = rng.normal(size=(6, 2, 3))
    done = np.zeros((6, 2), dtype=bool)
    done[2, 1] = True
    batch = toy_batch(obs, rng.uniform(-1, 1, (6, 2, 2)), obs + 0.1, done)
    batch.terminated[:] = done
    plain = GAIfO(toy_ctx(toy_demos(s_e, s_e), 3), GAIfOParams(reward_form="airl", absorbing=False)).reward(batch)
    r = algo.reward(batch)
    gamma = algo.ctx.gamma
    np.testing.assert_allclose(r[~done], plain[~done], rtol=1e-6)
    assert r[2, 1] == pytest.approx(plain[2, 1] + gamma / (1 - gamma) * plain.min(), rel=1e-6)

