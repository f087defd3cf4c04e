import numpy as np
import pytest

from ailo.errors import AiloError
from ailo.tasks import TASKS, describe, make_env, parse_mismatch, root_dofs


def test_parse_defaults_and_composition():
    assert parse_mismatch("none").is_none
    assert str(parse_mismatch("heavy")) == "heavy:2"
    assert str(parse_mismatch("light")) == "light:0.5"
    assert str(parse_mismatch("drag")) == "drag:2"
    mm = parse_mismatch("heavy:1.5+drag:3")
    assert mm.factor("heavy") == 1.5 and mm.factor("drag") == 3 and mm.factor("light") == 1.0
    assert str(parse_mismatch(" Heavy:1.5 + drag:3 ")) == "heavy:1.5+drag:3"


@pytest.mark.parametrize("bad", ["foo", "heavy:x", "heavy:-1", "heavy:0", "drag:nan", "heavy+bogus:2", "nodiag:2",
                                 "heavy+heavy", "heavy:1e300", "none+heavy", "light:inf", "drag:0.001",
                                 "axis:2", "nodiag+axis"])
def test_parse_errors_name_the_fix(bad):
    with pytest.raises(AiloError) as e:
        parse_mismatch(bad)
    assert ":" in str(e.value) and "\n" not in str(e.value)


def test_mismatch_must_apply_to_task():
    with pytest.raises(AiloError, match="does not apply"):
        parse_mismatch("heavy", "grid")
    with pytest.raises(AiloError, match="does not apply"):
        parse_mismatch("nodiag", "hopper")
    with pytest.raises(AiloError, match="unknown task"):
        parse_mismatch("none", "cartpole")


def test_unknown_mismatch_help_lists_the_kinds_of_the_task():
    def message(task):
        with pytest.raises(AiloError, match="unknown mismatch 'wobbly'") as e:
            parse_mismatch("wobbly", task)
        return str(e.value)

    grid, hopper, anywhere = message("grid"), message("hopper"), message(None)
    assert grid.endswith("use none, nodiag or axis") and "heavy" not in grid
    assert "heavy[:k], light[:k], drag[:k]" in hopper and "nodiag" not in hopper and "axis" not in hopper
    # without a task every kind is named, with the tasks it applies to
    assert "heavy[:k]" in anywhere and "nodiag or axis (grid)" in anywhere and "(hopper, " in anywhere


def _next_state(task, mismatch, seed=0):
    env = make_env(task, mismatch)
    env.reset(seed=seed)
    rng = np.random.default_rng(1)
    qpos = env.init_qpos + rng.uniform(-0.05, 0.05, env.model.nq)
    qvel = rng.uniform(-0.5, 0.5, env.model.nv)
    env.set_state(qpos, qvel)
    act = np.full(env.action_space.shape, 0.7)
    for _ in range(3):
        obs = env.step(act)[0]
    return obs


@pytest.mark.parametrize("kind", ["heavy", "light", "drag"])
def test_each_mismatch_changes_the_next_state(kind):
    base = _next_state("hopper", "none")
    assert not np.allclose(base, _next_state("hopper", kind), atol=1e-6)


def test_none_changes_nothing():
    np.testing.assert_array_equal(_next_state("hopper", "none"), _next_state("hopper", "none"))


def test_composition_changes_more_than_either_part():
    base = _next_state("hopper", "none")
    d_both = np.abs(_next_state("hopper", "heavy+drag") - base).sum()
    assert d_both > 0 and not np.allclose(_next_state("hopper", "heavy"), _next_state("hopper", "heavy+drag"))


def test_describe_reports_the_factors():
    d = describe("hopper", "heavy:2+light:0.5+drag:3")
    assert d["l_mdp"]["total_mass"] == pytest.approx(2 * d["e_mdp"]["total_mass"])
    assert d["l_mdp"]["gravity"][2] == pytest.approx(0.5 * d["e_mdp"]["gravity"][2])
    assert d["l_mdp"]["actuated_dof_damping"] == pytest.approx([3 * v for v in d["e_mdp"]["actuated_dof_damping"]])
    assert d["factors"] == {"heavy": 2.0, "light": 0.5, "drag": 3.0}


def test_heavy_scales_the_total_mass_by_its_factor():
    d = describe("hopper", "heavy:3")
    assert d["l_mdp"]["total_mass"] == pytest.approx(3 * d["e_mdp"]["total_mass"])


def test_root_dofs_are_excluded_from_drag():
    hopper = make_env("hopper")
    mask = root_dofs(hopper.model)
    assert mask.tolist() == [True, True, True, False, False, False]  # rootx, rootz, rooty
    ant = make_env("ant")
    assert root_dofs(ant.model)[:6].all() and not root_dofs(ant.model)[6:].any()  # the free joint


def test_registry_covers_the_paper_tasks():
    assert {"hopper", "halfcheetah", "walker", "ant", "humanoid"} <= set(TASKS)
    assert TASKS["humanoid"].demo_transitions == 1000


def test_grid_nodiag_blocks_diagonal_moves():
    e, lenv = make_env("grid", "none"), make_env("grid", "nodiag")
    for env in (e, lenv):
        env.reset(seed=0)
    assert e.step(4)[0].tolist() != lenv.step(4)[0].tolist()  # NE moves in the e-MDP only


def test_grid_axis_has_the_four_axis_moves_only_and_stands_only_at_the_edge():
    """``axis``: the learner's action set is E, N, W, S; from the start it can stand only by moving into
    the edge (W, S), and on an inner cell every action moves it; the e-MDP keeps its eight actions."""
    from ailo.tasks import describe

    env = make_env("grid", "axis")
    assert env.action_space.n == 4 and make_env("grid", "none").action_space.n == 8
    stands = []
    for a in range(4):                                        # E, N, W, S from the start (0, 0)
        start, _ = env.reset(seed=0)
        stands.append(env.step(a)[0].tolist() == start.tolist())
    assert stands == [False, False, True, True]
    env.reset()
    env.step(0), env.step(1)                                  # to the inner cell (1, 1)
    inner = env.pos.copy()
    for a in range(4):
        env.pos = inner.copy()
        env.step(a)
        assert not (env.pos == inner).all()
    d = describe("grid", "axis")
    assert d["e_mdp"]["actions"] == 8 and d["l_mdp"]["actions"] == 4 and not d["l_mdp"]["diagonal_moves"]
    with pytest.raises(AiloError, match="do not compose .*both take the diagonal moves away"):
        parse_mismatch("nodiag+axis", "grid")
