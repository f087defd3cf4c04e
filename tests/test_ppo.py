import numpy as np
import pytest

from ailo.errors import AiloError
from ailo.ppo import MaxEntPPO, PPOConfig
from ailo.rollout import collect
from ailo.vec_env import VecEnv
from ailo.trainer import TrainConfig, Trainer
from conftest import same_rows, tiny_config


def _cfg(**kw):
    """One env, the update without annealing or reward scaling, unless a test says otherwise."""
    return PPOConfig(**{"n_envs": 1, "epochs": 5, "lr_anneal": False, "normalize_reward": False, **kw})


def _batch(ppo, n_steps=64):
    vec = VecEnv("hopper", "none", 1, seed=0)
    vec.reset()
    return collect(vec, ppo.policy, ppo.normalize, n_steps, np.random.default_rng(0))


def test_alpha_falls_when_entropy_is_above_target_and_rises_below():
    vec = VecEnv("hopper", "none", 1, seed=0)
    for target, direction in ((-3.0, -1), (50.0, +1)):    # initial entropy: ~1.6 nats (at most 3 log 2)
        ppo = MaxEntPPO(vec.observation_space, vec.action_space,
                        _cfg(n_steps=64, minibatch=32, entropy_target=target))
        a0 = ppo.alpha
        batch = _batch(ppo)
        for _ in range(3):
            ppo.update(batch, batch.env_reward, np.random.default_rng(0))
        assert np.sign(ppo.alpha - a0) == direction


def test_alpha_holds_the_applied_actions_entropy_at_its_target():
    # a reward that pays for one action everywhere narrows the policy without end; with alpha tuned
    # toward the target the squashed policy's entropy comes back to it and stays near it, with the
    # entropy term in the reward (the default) or in the loss
    vec = VecEnv("hopper", "none", 1, seed=0)
    vec.reset()
    ends = {}
    for alpha_lr, bonus in ((0.0, "reward"), (0.05, "reward"), (0.05, "loss")):
        ppo = MaxEntPPO(vec.observation_space, vec.action_space,
                        _cfg(n_steps=256, minibatch=64, epochs=4, lr=3e-3, entropy_target=0.0, init_alpha=1e-3,
                                  alpha_lr=alpha_lr, entropy_bonus=bonus))
        rng = np.random.default_rng(0)
        trace = []
        for _ in range(120):
            batch = collect(vec, ppo.policy, ppo.normalize, 256, rng)
            reward = -np.square(batch.act - 0.3).sum(-1)
            trace.append(ppo.update(batch, reward, rng)["entropy"])
        ends[alpha_lr, bonus] = float(np.mean(trace[-40:]))
    assert ends[0.0, "reward"] < -2.0, ends                # alpha fixed at 1e-3: far below the target
    assert abs(ends[0.05, "reward"]) < 0.6, ends           # tuned alpha: back at the target
    assert abs(ends[0.05, "loss"]) < 0.6, ends


def test_shaped_reward_subtracts_alpha_log_pi():
    vec = VecEnv("hopper", "none", 1, seed=0)
    ppo = MaxEntPPO(vec.observation_space, vec.action_space, _cfg(n_steps=64, minibatch=32, init_alpha=0.5,
                                                                       entropy_bonus="reward"))
    batch = _batch(ppo)
    shaped = ppo.shaped_reward(batch, batch.env_reward)
    np.testing.assert_allclose(shaped, batch.env_reward - 0.5 * batch.logp, rtol=1e-6)


def test_entropy_absorbing_gives_each_terminal_step_the_discounted_mean_entropy_reward():
    # ending an episode neither dodges nor collects the MaxEnt term: the terminal step carries what
    # an absorbing state would pay forever at the batch's mean rate; other steps are untouched
    vec = VecEnv("hopper", "none", 1, seed=0)
    cfg = _cfg(n_steps=64, minibatch=32, init_alpha=0.5, entropy_bonus="reward", entropy_absorbing=True)
    ppo = MaxEntPPO(vec.observation_space, vec.action_space, cfg)
    batch = _batch(ppo)
    batch.terminated[:] = False
    batch.terminated[[10, 40], 0] = True
    shaped = ppo.shaped_reward(batch, batch.env_reward)
    base = batch.env_reward - 0.5 * batch.logp
    mean_entropy_reward = float((-0.5 * batch.logp).mean())
    expected = base + batch.terminated * (cfg.gamma / (1 - cfg.gamma) * mean_entropy_reward)
    np.testing.assert_allclose(shaped, expected, rtol=1e-6)
    assert not np.allclose(shaped[10, 0], base[10, 0]) and np.allclose(shaped[11:40], base[11:40])
    with pytest.raises(AiloError, match="entropy-bonus=reward"):
        _cfg(entropy_bonus="loss", entropy_absorbing=True)


def test_ppo_learns_the_grid_world_on_its_true_reward():
    # a small alpha: in the grid the episode ends on success, so a large entropy bonus per step
    # would pay the agent for *not* reaching the goal (MaxEnt RL's survival bias)
    cfg = TrainConfig(task="grid", mismatch="none", algo="rl", steps=16_000, seed=0, eval_every=0,
                      ppo=PPOConfig(n_envs=4, n_steps=128, minibatch=128, lr=1e-3, init_alpha=1e-4))
    tr = Trainer(cfg)
    first = tr.step()["train_return"]
    tr.run()
    assert first < 0.5
    assert tr.rows[-1]["eval_return"] == 1.0           # the greedy policy reaches the goal


def _tiny(seed=0, **kw):
    return tiny_config("rl", mismatch="light", iterations=4, eval_every=2, seed=seed, n_steps=128,
                       ppo={"epochs": 2}, **kw)


def test_seeded_runs_repeat_exactly_and_seeds_differ():
    a, b, c = Trainer(_tiny()), Trainer(_tiny()), Trainer(_tiny(seed=1))
    for t in (a, b, c):
        t.run()
    same_rows(a.rows, b.rows)
    assert a.rows[-1]["policy_loss"] != c.rows[-1]["policy_loss"]


def test_resume_after_kill_gives_identical_results(tmp_path):
    ref = Trainer(_tiny())
    ref.run()
    first = Trainer(_tiny())
    for _ in range(2):
        first.step()
    first.save_checkpoint(tmp_path / "ck")
    del first                                          # "killed"
    second = Trainer(_tiny())
    assert second.resume(tmp_path / "ck")
    second.run()
    same_rows(ref.rows, second.rows)
    for k, v in ref.ppo.policy.state_dict().items():
        assert (second.ppo.policy.state_dict()[k] == v).all()


def test_target_kl_stops_the_epochs_early():
    vec = VecEnv("hopper", "none", 1, seed=0)
    runs = {}
    for target in (None, 1e-6):
        ppo = MaxEntPPO(vec.observation_space, vec.action_space,
                        _cfg(n_steps=256, minibatch=32, epochs=5, lr=1e-3, target_kl=target))
        batch = _batch(ppo, 256)
        runs[target] = ppo.update(batch, batch.env_reward, np.random.default_rng(0))["ppo_epochs"]
    assert runs[None] == 5 and runs[1e-6] < 2


def test_hopper_learners_get_the_tasks_entropy_target_and_experts_keep_minus_the_action_dims():
    """Hopper names its own target (-6, ``TaskSpec.entropy_target``) and so does the grid (0.2): a run
    that gives none gets it, written into its config as a number; a given target wins; a task without
    one keeps -|A| (Walker: -6) and its config's "none"; ``train-expert``'s recipe is the action space's."""
    import math

    from ailo.stages.train_expert import expert_ppo
    from ailo.trainer import Trainer
    from conftest import tiny_config

    t = Trainer(tiny_config("rl", mismatch="heavy", iterations=1))
    assert t.ppo.entropy_target == -6.0 and t.cfg.ppo.entropy_target == -6.0
    assert t.cfg.to_dict()["ppo"]["entropy_target"] == -6.0 and t.fingerprint()["ppo.entropy-target"] == -6.0
    t.close()
    t = Trainer(tiny_config("rl", iterations=1, ppo={"entropy_target": -2.5}))
    assert t.ppo.entropy_target == -2.5
    t.close()
    g = Trainer(tiny_config("rl", task="grid", iterations=1))
    assert g.ppo.entropy_target == 0.2 and g.cfg.ppo.entropy_target == 0.2 and g.fingerprint()["ppo.entropy-target"] == 0.2
    g.close()
    g = Trainer(tiny_config("rl", task="grid", iterations=1, ppo={"entropy_target": 0.5 * math.log(8)}))
    assert g.ppo.entropy_target == pytest.approx(0.5 * math.log(g.vec.action_space.n))      # the former default
    g.close()
    w = Trainer(tiny_config("rl", task="walker", iterations=1))
    assert w.cfg.ppo.entropy_target is None and w.ppo.entropy_target == -6.0 == -w.vec.action_space.shape[0]
    assert w.fingerprint()["ppo.entropy-target"] == w.ppo.entropy_target
    w.close()
    assert expert_ppo("hopper", None).entropy_target == -3.0
    assert expert_ppo("walker", {"lr": "1e-4"}).entropy_target == -6.0
    assert expert_ppo("hopper", {"entropy-target": "-6"}).entropy_target == -6.0
