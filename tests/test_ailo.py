import numpy as np
import pytest
import torch

from ailo.algorithms.ailo import AILO, AILOParams, advisor_awr_loss, advisor_surrogate, importance_weights
from ailo.algorithms.base import Context
from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.gridworld import GridWorld
from ailo.nets import GaussianPolicy, RunningNorm, SquashedGaussianPolicy
from ailo.ppo import MaxEntPPO, PPOConfig
from ailo.red import REDConfig, pretrain_red
from ailo.rewards import Discriminator, train_classifier
from ailo.rollout import Batch, collect
from ailo.trainer import TrainConfig, Trainer
from conftest import same_rows, synthetic_hopper, tiny_config


def test_state_classifier_recovers_the_density_ratio_of_two_gaussians():
    # expert N(0,1), learner N(1,1): log rho_e/rho_pi = -x + 1/2
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    norm = RunningNorm(1)
    d = Discriminator(1, 1, norm, use_state=True, hidden=(32, 32))
    opt = torch.optim.Adam(d.parameters(), lr=3e-3)
    xe = torch.as_tensor(rng.standard_normal((4000, 1)), dtype=torch.float32)
    xl = torch.as_tensor(rng.standard_normal((4000, 1)) + 1.0, dtype=torch.float32)
    train_classifier(d, opt, xe, xl, updates=1500, batch=256, gp_coef=0.0, rng=rng)
    grid = np.linspace(-1.0, 2.0, 13)[:, None]
    est = d.logits(grid)
    np.testing.assert_allclose(est, -grid[:, 0] + 0.5, atol=0.3)


def test_is_weighted_advisor_gradient_equals_the_on_policy_gradient_in_expectation():
    # bandit: behaviour pi = N(0, 1), advisor pi~ = N(mu, 0.5), reward r(a) = exp(-(a - 1)^2)
    rng = np.random.default_rng(0)
    mu, sd = 0.3, 0.5

    def grad_estimate(a, logp_beh, mode, advantage):
        m = torch.tensor(mu, requires_grad=True)
        a_t = torch.as_tensor(a, dtype=torch.float64)
        logp_adv = torch.distributions.Normal(m, sd).log_prob(a_t)
        r = torch.exp(-(a_t - 1) ** 2)
        loss, _ = advisor_surrogate(logp_adv, torch.as_tensor(logp_beh), torch.zeros(len(a), dtype=torch.float64), r,
                                    mode=mode, clip=1e9, advantage=advantage)
        loss.backward()
        return -float(m.grad)

    # on-policy reference: E_{a~pi~}[r(a) d/dmu log pi~(a)], by a large Monte-Carlo sample
    a_on = mu + sd * rng.standard_normal(2_000_000)
    ref = float(np.mean(np.exp(-(a_on - 1) ** 2) * (a_on - mu) / sd**2))
    est_plain = []
    for _ in range(200):
        a = rng.standard_normal(2000)
        logp_beh = -0.5 * a**2 - 0.5 * np.log(2 * np.pi)
        est_plain.append(grad_estimate(a, logp_beh, "plain", "none"))
    assert np.mean(est_plain) == pytest.approx(ref, rel=0.05)
    a = rng.standard_normal(400_000)
    logp_beh = -0.5 * a**2 - 0.5 * np.log(2 * np.pi)
    assert grad_estimate(a, logp_beh, "self-normalized", "centered") == pytest.approx(ref, rel=0.05)
    # standardized: the same direction, divided by the weighted std of r under pi~
    r_on = np.exp(-(a_on - 1) ** 2)
    assert grad_estimate(a, logp_beh, "self-normalized", "standardized") == pytest.approx(ref / r_on.std(), rel=0.05)


def _constant_gaussian(mean: float, std: float, cls=GaussianPolicy) -> GaussianPolicy:
    """A 1-D policy on [-1, 1] that ignores its (1-D) input: mean = the last layer's bias."""
    pol = cls(1, 1, hidden=(4,), low=[-1.0], high=[1.0])
    with torch.no_grad():
        for m in pol.body:
            if isinstance(m, torch.nn.Linear):
                m.weight.zero_()
                m.bias.zero_()
        pol.body[-1].bias.fill_(mean)
        pol.log_std.fill_(np.log(std))
    return pol


def test_applied_action_likelihood_of_the_clipped_gaussian():
    pol = _constant_gaussian(0.5, 0.5)
    obs = torch.zeros(4, 1)
    act = torch.tensor([[1.0], [3.0], [0.2], [-7.0]])
    p = pol.log_prob_applied(obs, act).exp().detach().numpy()
    upper, lower = 1 - 0.841344746, 0.001349898          # 1 - Phi(1), Phi(-3)
    density = np.exp(-0.5 * 0.6**2) / (0.5 * np.sqrt(2 * np.pi))
    np.testing.assert_allclose(p, [upper, upper, density, lower], rtol=1e-5)
    far = _constant_gaussian(130.0, 0.08)                # a mean far past the bounds: still finite
    lp = far.log_prob_applied(obs, act).detach()
    assert torch.isfinite(lp[2]) and float(lp[0]) == pytest.approx(0.0, abs=1e-6)


def test_squashed_policy_density_and_entropy_match_numerical_integration():
    # a = c + h tanh(u), u ~ N(0.7, 0.8^2), on bounds [-0.4, 1.2]: c = 0.4, h = 0.8
    pol = SquashedGaussianPolicy(1, 1, hidden=(4,), low=[-0.4], high=[1.2])
    with torch.no_grad():
        for m in pol.body:
            if isinstance(m, torch.nn.Linear):
                m.weight.zero_()
                m.bias.zero_()
        pol.body[-1].bias.fill_(0.7)
        pol.log_std.fill_(np.log(0.8))
    pol.sync_numpy()
    a = np.linspace(-0.4, 1.2, 200_001)[1:-1]
    u = np.arctanh((a[:, None] - 0.4) / 0.8)
    obs = torch.zeros(len(a), 1)
    dens = pol.log_prob(obs, torch.as_tensor(u, dtype=torch.float32)).detach().double().exp().numpy()
    da = a[1] - a[0]
    assert dens.sum() * da == pytest.approx(1.0, abs=1e-3)               # a density over the applied action
    p_hist, edges = np.histogram(pol.applied_np(0.7 + 0.8 * np.random.default_rng(0).standard_normal(400_000)),
                                 bins=16, range=(-0.4, 1.2), density=True)
    mids = (edges[:-1] + edges[1:]) / 2
    np.testing.assert_allclose(p_hist[2:-2], np.interp(mids, a, dens)[2:-2], rtol=0.03)
    h_num = -(dens * np.log(dens)).sum() * da                           # entropy of the applied action
    est = pol.entropy_estimate(torch.zeros(200_000, 1), np.random.default_rng(1))
    assert est == pytest.approx(h_num, abs=0.01)
    assert h_num < np.log(1.6)                                          # below the uniform's on the bounds
    _, logp = pol.act_np(np.zeros((5, 1)), np.random.default_rng(2))    # the sampler's log-prob is the density's
    raw, _ = pol.act_np(np.zeros((5, 1)), np.random.default_rng(2))
    np.testing.assert_allclose(logp, pol.log_prob(torch.zeros(5, 1), torch.as_tensor(raw, dtype=torch.float32))
                               .detach().numpy(), rtol=1e-5)


def test_advisor_with_a_baseline_finds_the_reward_peak_and_without_it_imitates_the_data():
    # behaviour N(0, 1), reward exp(-(a - 0.5)^2 / 0.1), advisor N(mu, sigma) fit by Eq. 5, self-normalized weights
    rng = np.random.default_rng(0)
    a = torch.as_tensor(rng.standard_normal(4000), dtype=torch.float32)
    logp_beh = -0.5 * a**2 - 0.5 * float(np.log(2 * np.pi))
    r = torch.exp(-(a - 0.5) ** 2 / 0.1)
    out = {}
    for advantage in ("none", "centered", "standardized"):
        mu, log_std = torch.zeros((), requires_grad=True), torch.zeros((), requires_grad=True)
        opt = torch.optim.Adam([mu, log_std], lr=1e-2)
        for _ in range(1000):
            logp = torch.distributions.Normal(mu, log_std.exp()).log_prob(a)
            loss, stats = advisor_surrogate(logp, logp_beh, torch.zeros(len(a)), r, "self-normalized", 10.0, advantage)
            opt.zero_grad()
            loss.backward()
            opt.step()
            with torch.no_grad():
                log_std.clamp_(min=-2.5)
        out[advantage] = (float(mu.detach()), float(log_std.detach()), stats["is_ess"])
    for advantage in ("centered", "standardized"):
        mu, log_std, ess = out[advantage]
        assert abs(mu - 0.5) < 0.1 and log_std < -1.8 and ess > 0.01     # on the reward's peak, still on the data
    mu, log_std, _ = out["none"]
    # without a baseline: the fixed point is the reward-weighted sample, N(0.5, 0.05) times N(0, 1) ~ std 0.22
    assert abs(mu - 0.48) < 0.1 and log_std == pytest.approx(np.log(0.218), abs=0.15)
    assert out["centered"][1] < log_std - 0.3                       # the policy gradient keeps sharpening
    # a constant reward with a baseline gives no gradient at all
    mu0 = torch.zeros((), requires_grad=True)
    loss, _ = advisor_surrogate(torch.distributions.Normal(mu0, 1.0).log_prob(a), logp_beh, torch.zeros(len(a)),
                                torch.ones_like(r), "self-normalized", 10.0, "standardized")
    loss.backward()
    assert float(mu0.grad) == 0.0


def test_awr_advisor_moves_to_the_reward_within_the_behaviours_support():
    # behaviour N(0, 1), reward exp(-(a - 0.5)^2 / 0.1): the KL-regularized optimum pi ∝ pi_b exp(A / beta)
    rng = np.random.default_rng(0)
    a = torch.as_tensor(rng.standard_normal(4000), dtype=torch.float32)
    r = torch.exp(-(a - 0.5) ** 2 / 0.1)
    mu, log_std = torch.zeros((), requires_grad=True), torch.zeros((), requires_grad=True)
    opt = torch.optim.Adam([mu, log_std], lr=1e-2)
    for _ in range(800):
        logp = torch.distributions.Normal(mu, log_std.exp()).log_prob(a)
        loss, stats = advisor_awr_loss(logp, torch.zeros(len(a)), r, temperature=0.5)
        opt.zero_grad()
        loss.backward()
        opt.step()
    # the weighted MLE's fixed point: the exp(A / beta)-weighted sample's mean and std
    w = np.exp((r.numpy() - r.numpy().mean()) / (0.5 * r.numpy().std()))
    w = np.minimum(w, np.median(w) * 10)
    w /= w.sum()
    m = float((w * a.numpy()).sum())
    sd = float(np.sqrt((w * (a.numpy() - m) ** 2).sum()))
    assert float(mu.detach()) == pytest.approx(m, abs=0.02)
    assert float(log_std.detach().exp()) == pytest.approx(sd, rel=0.05)
    assert 0.2 < m < 0.6 and sd < 0.8 and stats["is_ess"] > 0.1      # toward the peak, on the data
    # a constant reward leaves only the state weights: plain imitation of the behaviour
    loss, _ = advisor_awr_loss(torch.distributions.Normal(torch.tensor(0.0), 1.0).log_prob(a), torch.zeros(len(a)),
                               torch.ones_like(r))
    assert float(loss) == pytest.approx(float(-torch.distributions.Normal(0.0, 1.0).log_prob(a).mean()), rel=1e-5)


def test_importance_weights_self_normalize_and_report_ess():
    c, ess = importance_weights(torch.zeros(10), "self-normalized", 10.0)
    assert float(c.sum()) == pytest.approx(1.0) and ess == pytest.approx(1.0)
    c, ess = importance_weights(torch.tensor([0.0] * 9 + [5.0]), "self-normalized", 1e9)
    assert ess < 0.2
    c, _ = importance_weights(torch.tensor([0.0, 10.0]), "clipped", 3.0)
    assert float(c.max()) == pytest.approx(1.5)   # exp(10) clipped at 3, divided by n = 2


def _grid_demos():
    env = GridWorld()
    cells = [np.array([i, i]) for i in range(env.size)]
    s = np.stack([env.obs_of(c) for c in cells[:-1]])
    s2 = np.stack([env.obs_of(c) for c in cells[1:]])
    return Demos(s.astype(np.float32), s2.astype(np.float32), "grid", "grid", "none", 1.0, 0.0, 1, 0)


@pytest.mark.parametrize("update", ["awr", "pg"])
def test_advisor_picks_the_move_closest_to_the_next_expert_state_in_the_grid_world(update):
    torch.manual_seed(0)
    demos = _grid_demos()
    red = pretrain_red(demos, REDConfig(epochs=400, folds=5, ensemble=5))
    env = GridWorld(allow_diagonal=False)
    ppo = MaxEntPPO(env.observation_space, env.action_space, PPOConfig(n_envs=1, n_steps=40, minibatch=8))
    ctx = Context(ppo, env.observation_space, env.action_space, np.random.default_rng(0),
                  torch.Generator().manual_seed(0), demos, red)
    algo = AILO(ctx, AILOParams(advisor_lr=1e-3, advisor_entropy=0.05, advisor_update=update))
    # l-MDP data of a uniform learner at every expert state: all 8 moves
    s, a, s2 = [], [], []
    for i in range(env.size - 1):
        for move in range(8):
            c = np.array([i, i])
            s.append(env.obs_of(c))
            a.append([move])
            s2.append(env.obs_of(env.next_cell(c, move)))
    n = len(s)
    act = np.array(a, float)[:, None]
    logp = np.full((n, 1), np.log(1 / 8))
    batch = Batch(np.array(s)[:, None], np.array(s2)[:, None], act, act, logp, logp, np.zeros((n, 1)),
                  np.zeros((n, 1), bool), np.zeros((n, 1), bool))
    for _ in range(100):
        algo.update_models(batch)
        algo.after_policy(batch)
    expert = demos.observations.astype(np.float64)
    with torch.no_grad():
        probs = algo.advisor.probs(torch.as_tensor(algo.norm.normalize(expert), dtype=torch.float32)).numpy()
    # from (i, i) the expert went to (i+1, i+1); without diagonals E or N is one move away, all else farther
    assert set(probs.argmax(1).tolist()) <= {0, 1}, probs.round(2)


def _tiny_ailo(seed=0):
    return tiny_config("ailo", mismatch="heavy", iterations=3, eval_every=3, seed=seed)


@pytest.fixture(scope="module")
def hopper_demos_and_red():
    return synthetic_hopper()


def test_seeded_ailo_run_repeats_exactly_and_resumes_exactly(tmp_path, hopper_demos_and_red):
    demos, red = hopper_demos_and_red
    a, b = Trainer(_tiny_ailo(), demos, red), Trainer(_tiny_ailo(), demos, red)
    a.run()
    b.step()
    b.save_checkpoint(tmp_path / "ck")
    c = Trainer(_tiny_ailo(), demos, red)
    c.resume(tmp_path / "ck")
    c.run()
    d = Trainer(_tiny_ailo(), demos, red)
    d.run()
    same_rows(a.rows, d.rows)
    same_rows(a.rows, c.rows)
    row = a.rows[-1]
    for key in ("red_learner", "is_ess", "f_acc_advisor", "d_state_acc_expert", "advisor_normalized", "eval_normalized"):
        assert key in row and np.isfinite(row[key]), key


def _resumed_after_one_step(config, demos, red, tmp_path) -> list:
    """The rows of a run of ``config()`` checkpointed after one iteration and resumed to the end."""
    b = Trainer(config(), demos, red)
    b.step()
    b.save_checkpoint(tmp_path / "ck")
    b.close()
    c = Trainer(config(), demos, red)
    c.resume(tmp_path / "ck")
    c.run()
    c.close()
    return c.rows


def _advice_of_a_distinct_advisor(demos, red, params: dict, check=None) -> float:
    """``f_advice`` after 4 iterations with a frozen advisor that advises a clearly different
    action; ``check(trainer)`` runs before them."""
    c = _tiny_ailo()
    c.algo_params = {"advisor-lr": 0.0, "disc-lr": 1e-3, "disc-updates": 50, **params}
    t = Trainer(c, demos, red)
    with torch.no_grad():
        t.algo.advisor.body[-1].bias.fill_(1.5)
        t.algo.advisor.log_std.fill_(-2.0)
    t.algo.advisor.sync_numpy()
    if check:
        check(t)
    for _ in range(4):
        row = t.step()
    t.close()
    return row["f_advice"]


def test_contrast_rows_make_f_omega_tell_the_advisors_actions_from_the_learners(hopper_demos_and_red):
    """With the learner's own actions at the expert states among f_omega's fake rows, f_omega must
    use the action there; without them the states alone separate advisor from learner pairs."""
    demos, red = hopper_demos_and_red

    def contrast_rows(t):
        s, a = t.algo.contrast_pairs(1000)
        assert s.shape == (1000, demos.observations.shape[1]) and a.shape == (1000, 3)
        assert np.isin(s[:, 0], t.algo.expert_s[:, 0]).all() and np.abs(a).max() <= 1.0

    advice = {k: _advice_of_a_distinct_advisor(demos, red, {"advisor-contrast": k}, contrast_rows if k else None)
              for k in (0.0, 0.5)}
    assert advice[0.5] > advice[0.0] + 0.5, advice


def test_r1_weights_scale_each_input_part_of_the_penalty():
    """A weight per input column: 0 on the action leaves only the state's gradient in R1."""
    from ailo.rewards import r1_penalty
    torch.manual_seed(0)
    d = Discriminator(2, 3, RunningNorm(2), use_action=True, hidden=(8,))
    w = d.input_weights(action=0.0)
    assert w.tolist() == [1.0, 1.0, 0.0, 0.0, 0.0]
    x = torch.randn(64, 5)
    x_req = x.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(d(x_req).sum(), x_req)
    assert torch.allclose(r1_penalty(d, x, w), g[:, :2].pow(2).sum(-1).mean())
    assert torch.allclose(r1_penalty(d, x), g.pow(2).sum(-1).mean())
    assert torch.allclose(r1_penalty(d, x, d.input_weights()), r1_penalty(d, x))
    d_next = Discriminator(2, 3, RunningNorm(2), use_next_state=True)
    assert d_next.input_weights(next_state=2.0).tolist() == [1, 1, 2, 2]


def test_no_r1_on_the_action_lets_f_omega_carry_more_advice(hopper_demos_and_red):
    """With R1 on f_omega's state inputs only, f_omega may be steep in the action: it scores an
    advisor that advises a different action further above the learner's action than with R1 on all."""
    demos, red = hopper_demos_and_red

    def weights(w):
        def check(t):
            assert (t.algo.f_gp_weights is None) == (w == 1.0), w       # 1: the old computation, unweighted
        return check

    advice = {w: _advice_of_a_distinct_advisor(demos, red, {"f-action-gp": w}, weights(w)) for w in (1.0, 0.0)}
    assert advice[0.0] > advice[1.0] + 0.5, advice


def test_lr_anneal_decays_every_own_optimizer_on_ppos_schedule_and_resumes_exactly(tmp_path, hopper_demos_and_red):
    demos, red = hopper_demos_and_red

    def cfg():
        c = _tiny_ailo()
        c.algo_params = {"lr-anneal": True, "advisor-lr": 1e-3}
        return c

    a = Trainer(cfg(), demos, red)
    lrs = []
    for _ in range(3):
        a.step()
        lrs.append([g["lr"] for opt, _ in a.algo.optimizers() for g in opt.param_groups])
    # set before each iteration to base * (1 - i / 3): the advisor at advisor-lr, f and D' at disc-lr
    np.testing.assert_allclose(lrs, [[1e-3 * f, 1e-4 * f, 1e-4 * f] for f in (1.0, 2 / 3, 1 / 3)], rtol=1e-12)
    same_rows(a.rows, _resumed_after_one_step(cfg, demos, red, tmp_path))
    plain = _tiny_ailo()
    plain.algo_params = {"advisor-lr": 1e-3, "lr-anneal": False}
    u = Trainer(plain, demos, red)
    u.run()
    assert u.rows[0]["f_loss"] == a.rows[0]["f_loss"]       # iteration 1 runs at the base rates
    assert u.rows[2]["f_loss"] != a.rows[2]["f_loss"]       # later ones do not


def test_learner_visits_the_expert_states_in_the_grid_world(tmp_path):
    """Joint AILO in the l-MDP without diagonal moves: the learner walks the expert's diagonal."""
    demos = _grid_demos()
    red = pretrain_red(demos, REDConfig(epochs=400, folds=5, ensemble=5))
    cfg = TrainConfig(task="grid", mismatch="nodiag", algo="ailo", steps=60_000, seed=0, eval_every=0,
                      # alpha fixed and small: the episode ends on success, so a tuned entropy bonus would
                      # pay for wandering (MaxEnt RL's survival bias; this test is about the reward)
                      ppo=PPOConfig(n_envs=4, n_steps=128, minibatch=128, lr=1e-3, init_alpha=1e-4, alpha_lr=0.0),
                      algo_params={"disc-lr": 1e-3, "advisor-lr": 1e-3, "advisor-entropy": 0.05, "gp-coef": 1.0,
                                   "reward-form": "airl", "advisor-update": "pg", "advisor-advantage": "centered"})
    tr = Trainer(cfg, demos, red)
    tr.run()
    env = GridWorld(allow_diagonal=False)
    rng = np.random.default_rng(1)
    visited, successes = set(), 0
    for _ in range(50):
        obs, _ = env.reset()
        for _ in range(env.max_episode_steps):
            a, _ = tr.ppo.policy.act_np(tr.ppo.normalize(obs[None]), rng)
            obs, r, term, _, _ = env.step(int(a[0]))
            visited.add(tuple(int(v) for v in env.pos))
            if term:
                successes += 1
                break
    expert_cells = {(i, i) for i in range(1, env.size)}
    assert expert_cells <= visited                   # every expert state, the goal included
    assert successes >= 10                           # a uniform policy without diagonals: ~0 of 50


def test_reset_advisor_raises_eq4_by_stepping_from_the_expert_states(hopper_demos_and_red):
    """advisor-update=reset: the advisor's on-policy estimate of Eq. 4 (mean r_RED one l-MDP step
    after its sampled actions at the expert states) rises; a task it cannot reset is refused."""
    demos, red = hopper_demos_and_red
    c = _tiny_ailo()
    c.algo_params = {"advisor-update": "reset"}
    t = Trainer(c, demos, red)
    torch.manual_seed(0)
    first = np.mean([t.algo.one_step_update(t.algo.step_from)["advisor_objective"] for _ in range(3)])
    for _ in range(24):
        t.algo.one_step_update(t.algo.step_from)
    last = np.mean([t.algo.one_step_update(t.algo.step_from)["advisor_objective"] for _ in range(3)])
    assert last > first + 0.04, (first, last)
    assert t.step()["advisor_reset_steps"] == len(t.algo.expert_s) * 4
    t.close()
    c.algo_params = {"advisor-update": "reset", "advisor-actions": 1}
    with pytest.raises(AiloError, match="advisor-actions >= 2"):
        Trainer(c, demos, red)
    grid = GridWorld()
    ctx = Context(None, grid.observation_space, grid.action_space, np.random.default_rng(0), torch.Generator(),
                  _grid_demos(), None)
    with pytest.raises(AiloError, match="does not allow"):
        AILO(ctx, AILOParams(advisor_update="reset"))


def test_model_advisor_fits_the_learners_dynamics_and_resumes_exactly(tmp_path, hopper_demos_and_red):
    """advisor-update=model: the dynamics model's error on the rollouts falls, it is part of the
    checkpoint (a resumed run repeats the uninterrupted one), and the probe reports its error at
    the expert states."""
    demos, red = hopper_demos_and_red

    def config():
        c = tiny_config("ailo", mismatch="heavy", iterations=4, eval_every=4)
        c.algo_params = {"advisor-update": "model", "model-epochs": 30}
        return c

    a = Trainer(config(), demos, red)
    a.run()
    assert "dyn" in a.algo.state_dict() and "dyn_opt" in a.algo.state_dict()
    losses = [r["model_loss"] for r in a.rows]
    assert losses[-1] < losses[0] / 2, losses
    assert a.rows[-1]["model_error_advisor"] >= 0 and "advisor_objective" in a.rows[-1]
    a.close()
    same_rows(a.rows, _resumed_after_one_step(config, demos, red, tmp_path))


def test_advisor_bc_makes_the_learner_take_the_advice_and_resumes_exactly(tmp_path, hopper_demos_and_red):
    """advisor-bc (a diagnostic): cloning the advisor's mean actions at the expert states into the
    learner closes the gap between their actions there, without pulling the learner's spread to the
    advisor's; the cloning optimizer is checkpointed."""
    demos, red = hopper_demos_and_red

    def config(bc=60):
        c = tiny_config("ailo", mismatch="heavy", iterations=3, eval_every=3)
        c.algo_params = {"advisor-lr": 0.0, "advisor-bc": bc, **({"advisor-bc-lr": 3e-3} if bc else {})}
        return c

    gaps, log_std = {}, {}
    for bc in (0, 60):
        t = Trainer(config(bc), demos, red)
        with torch.no_grad():                 # an advisor that advises a clearly different action
            t.algo.advisor.body[-1].bias.fill_(1.5)
            t.algo.advisor.log_std.fill_(-2.5)
        t.algo.advisor.sync_numpy()
        gaps[bc] = t.algo.action_gap()
        rows = [t.step() for _ in range(3)]
        gaps[bc] = (gaps[bc], rows[-1]["advisor_action_gap"])
        log_std[bc] = t.ppo.log_std
        assert ("advisor_bc_nll" in rows[-1]) == (bc > 0)
        t.close()
    assert gaps[0][1] > 0.8 * gaps[0][0], gaps        # without cloning the learner does its own thing
    assert gaps[60][1] < 0.3 * gaps[60][0], gaps      # with it, it takes the advice at the expert states
    assert abs(log_std[60] - log_std[0]) < 0.1, log_std
    a = Trainer(config(), demos, red)
    a.run()
    a.close()
    same_rows(a.rows, _resumed_after_one_step(config, demos, red, tmp_path))
    grid = GridWorld()
    ctx = Context(None, grid.observation_space, grid.action_space, np.random.default_rng(0), torch.Generator(),
                  _grid_demos(), None)
    with pytest.raises(AiloError, match="continuous action space"):
        AILO(ctx, AILOParams(advisor_bc=5))


def test_split_reward_is_the_state_logit_plus_the_policies_log_ratio_and_carries_the_advice(tmp_path,
                                                                                           hopper_demos_and_red):
    """f-form=split: the learner's logit is D''s logit plus log pi~(a|s) - log pi(a|s) of the applied
    action, recomputed here from the two policies; a distinct advisor's mean action then scores far
    above the learner's at the expert states (the learned f_omega carries almost none of it); and a
    run resumes exactly."""
    demos, red = hopper_demos_and_red
    c = _tiny_ailo()
    c.algo_params = {"f-form": "split"}
    t = Trainer(c, demos, red)
    t.step()
    algo, ppo = t.algo, t.ppo
    batch = collect(t.vec, ppo.policy, ppo.normalize, 64, t.rng)
    algo.update_models(batch)
    s, raw = batch.flat("obs"), batch.flat("raw")
    with torch.no_grad():
        raw_t = torch.as_tensor(raw, dtype=torch.float32)
        adv = algo.advisor.log_prob(torch.as_tensor(algo.norm.normalize(s), dtype=torch.float32), raw_t)
        lrn = ppo.policy.log_prob(torch.as_tensor(ppo.normalize(s), dtype=torch.float32), raw_t)
    expected = algo.reward_from(algo.d_state.logits(s) + (adv - lrn).double().numpy(), batch)
    np.testing.assert_allclose(algo.reward(batch), expected, rtol=1e-5, atol=1e-5)
    t.close()

    split = _advice_of_a_distinct_advisor(demos, red, {"f-form": "split"})
    net = _advice_of_a_distinct_advisor(demos, red, {})
    assert split > 1.0 and split > net + 1.0, (split, net)

    def config():
        k = _tiny_ailo()
        k.algo_params = {"f-form": "split"}
        return k
    a = Trainer(config(), demos, red)
    a.run()
    a.close()
    same_rows(a.rows, _resumed_after_one_step(config, demos, red, tmp_path))


def test_advisor_gamma_credits_an_action_with_the_discounted_r_red_that_follows_it(tmp_path, hopper_demos_and_red):
    """advisor-gamma > 0: the advisor's score of a learner action is the GAE advantage of r_RED along
    the learner's trajectory. With the critic at zero, a single r_RED at step k reaches the earlier
    steps of its episode as (gamma * lambda)^(k - t), and stops at the episode's end; the critic is
    then fit toward the returns; a run resumes exactly (critic and scale are checkpointed), and a
    checkpoint from before the critic's scale was the RMS is refused; the model advisor, one-step by
    construction, refuses advisor-gamma."""
    demos, red = hopper_demos_and_red

    def config():
        c = _tiny_ailo()
        c.algo_params = {"advisor-gamma": 0.9, "advisor-lambda": 0.8}
        return c

    def critic_at_zero(trainer):
        with torch.no_grad():
            trainer.algo.red_value.body[-1].weight.zero_()
            trainer.algo.red_value.body[-1].bias.zero_()
        return trainer.algo

    t = Trainer(config(), demos, red)
    batch = collect(t.vec, t.ppo.policy, t.ppo.normalize, 40, t.rng)
    batch.terminated[:] = False
    batch.truncated[:] = False
    batch.truncated[20, 0] = True                 # env 0's episode ends at step 20
    signal = np.zeros((40, batch.n_envs))
    signal[15, 0] = 1.0
    signal[25, 0] = 1.0                           # after the boundary: must not reach steps <= 20
    algo = critic_at_zero(t)
    adv, stats = algo.trajectory_advantage(batch, torch.as_tensor(signal.reshape(-1), dtype=torch.float32))
    adv = adv.numpy().reshape(40, batch.n_envs)
    scale = algo.red_scale.rms[0]
    expected = np.zeros(40)
    for k in (15, 25):
        start = 0 if k <= 20 else 21
        expected[start:k + 1] = (0.72 ** (k - np.arange(start, k + 1))) / scale
    np.testing.assert_allclose(adv[:, 0], expected, rtol=1e-5, atol=1e-6)
    assert np.all(adv[:, 1:] == 0)
    obs = torch.as_tensor(algo.norm.normalize(batch.obs[15, :1]), dtype=torch.float32)
    with torch.no_grad():
        assert float(algo.red_value(obs)) > 0.0   # the critic moved toward the return there
    assert "advisor_value_loss" in stats
    # the ablation's constant signal is scaled by its RMS (1), not by its std (0): its advantages stay
    # of order 1 (a survival count of the next steps, at most 1 / (1 - gamma * lambda) with V at zero)
    c_trainer = Trainer(config(), demos, red)
    const = critic_at_zero(c_trainer)
    adv_c, _ = const.trajectory_advantage(batch, torch.ones(40 * batch.n_envs))
    assert const.red_scale.rms[0] == pytest.approx(1.0)
    assert 0.9 < float(adv_c.max()) <= 1 / (1 - 0.72) + 1e-4
    c_trainer.close()
    t.close()

    a = Trainer(config(), demos, red)
    a.run()
    a.close()
    assert "advisor_value_loss" in a.rows[-1] and np.isfinite(a.rows[-1]["advisor_value_loss"])
    same_rows(a.rows, _resumed_after_one_step(config, demos, red, tmp_path))
    b = Trainer(config(), demos, red)
    b.step()
    old = b.state_dict()
    assert old["fingerprint"]["advisor-value-scale"] == "rms"
    del old["fingerprint"]["advisor-value-scale"]                   # as a version before 3dd83c5 wrote it
    with pytest.raises(AiloError, match="computed advisor-value-scale otherwise, so it would not resume exactly"):
        b.load_state_dict(old)
    b.close()
    one_step = Trainer(_tiny_ailo(), demos, red)
    assert "advisor-value-scale" not in one_step.fingerprint()     # gamma 0 computes as it always did
    one_step.close()
    m = _tiny_ailo()
    m.algo_params = {"advisor-gamma": 0.9, "advisor-update": "model"}      # model scores one step: refused
    with pytest.raises(AiloError, match="advisor-gamma=0.9 is not read without"):
        Trainer(m, demos, red)


# (setting, a value other than its default, settings under which it is read, settings under which it is not)
MODE_SETTINGS = [
    ("advisor-contrast", 0.2, {}, {"f-form": "split"}),
    ("f-action-gp", 0.0, {}, {"f-form": "split"}),
    ("model-hidden", "32,32", {"advisor-update": "model"}, {}),
    ("model-lr", 0.01, {"advisor-update": "model"}, {"advisor-update": "reset"}),
    ("model-epochs", 2, {"advisor-update": "model"}, {}),
    ("advisor-bc-lr", 1e-3, {"advisor-bc": 5}, {}),
    ("advisor-temperature", 1.0, {}, {"advisor-update": "pg"}),
    ("advisor-gamma", 0.9, {"advisor-update": "pg"}, {"advisor-update": "model"}),
    ("advisor-lambda", 0.8, {"advisor-gamma": 0.9}, {}),
    ("advisor-advantage", "none", {"advisor-update": "pg"}, {}),
    ("is-weights", "plain", {}, {"advisor-update": "model"}),
    ("is-clip", 5.0, {"advisor-update": "pg"}, {"is-weights": "plain"}),
]


@pytest.mark.parametrize("key, value, read, unread", MODE_SETTINGS, ids=[c[0] for c in MODE_SETTINGS])
def test_a_setting_of_one_mode_is_refused_where_that_mode_is_off(key, value, read, unread):
    """A value the run would not read fails where the config is made, with one line naming the mode it
    needs; the same value is taken where the mode is on, and the default is taken everywhere."""
    from ailo.config import build
    name = key.replace("-", "_")
    typed = getattr(build(AILOParams, {**read, key: value}), name)
    assert typed != getattr(AILOParams(), name)
    with pytest.raises(AiloError, match=rf"^setting {key}=\S+ is not read without .+: drop it, or also set ") as e:
        build(AILOParams, {**unread, key: value})
    assert "\n" not in str(e.value)
    default = getattr(AILOParams(), name)
    build(AILOParams, {**unread, key: default})                 # a stored config names every field
    with pytest.raises(AiloError, match=rf"^setting {key}=\S+ is not read without "):
        build(AILOParams, {**unread, key: default}, given=True)   # a user who names it expects it to act
    assert getattr(build(AILOParams, {**read, key: default}, given=True), name) == default
    built = build(AILOParams, unread)
    off = {u.replace("-", "_"): getattr(built, u.replace("-", "_")) for u in unread}
    with pytest.raises(AiloError, match=key):                   # a config made in code is checked the same way
        AILOParams(**off, **{name: typed})


def test_every_setting_of_one_mode_is_in_the_table_above():
    from dataclasses import fields
    declared = {f.name.replace("_", "-") for f in fields(AILOParams) if f.metadata.get("only")}
    assert declared == {c[0] for c in MODE_SETTINGS}
