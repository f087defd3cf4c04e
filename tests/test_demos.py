import h5py
import numpy as np
import pytest

from ailo.checkpoint import load_state, save_state
from ailo.demos import SCHEMA_VERSION, read_demos, write_demos
from ailo.errors import AiloError


def _write(path, n=8, dim=11, **kw):
    rng = np.random.default_rng(0)
    args = dict(task="hopper", mismatch="none", expert_return_mean=3000.0, expert_return_std=10.0, n_rollouts=2, seed=0)
    args.update(kw)
    write_demos(path, rng.standard_normal((n, dim)), rng.standard_normal((n, dim)), **args)


def test_round_trip(tmp_path):
    p = tmp_path / "d.h5"
    _write(p)
    d = read_demos(p)
    assert len(d) == 8 and d.obs_dim == 11 and d.task == "hopper" and d.mismatch == "none"
    assert d.expert_return_mean == 3000.0 and d.observations.dtype == np.float32
    assert d.attrs["schema_version"] == SCHEMA_VERSION and "torch" in d.attrs["library_versions"]
    with pytest.raises(ValueError):
        d.observations[0, 0] = 1.0                    # immutable


def _edit(path, fn):
    with h5py.File(path, "a") as f:
        fn(f)


@pytest.mark.parametrize("break_it, message", [
    (lambda f: f.__delitem__("observations"), "no dataset 'observations'"),
    (lambda f: f.attrs.__delitem__("expert_return_mean"), "lacks attribute 'expert_return_mean'"),
    (lambda f: f.attrs.__setitem__("schema_version", 99), "schema version 99"),
    (lambda f: f.attrs.__setitem__("task", "pong"), "unknown task 'pong'"),
    (lambda f: f.attrs.__setitem__("mismatch", "wobbly"), "bad mismatch"),
    (lambda f: (f.__delitem__("next_observations"), f.create_dataset("next_observations", data=np.zeros((8, 5)))),
     "same shape"),
    (lambda f: f["observations"].__setitem__((0, 0), np.nan), "NaN"),
    (lambda f: (f.__delitem__("observations"), f.create_dataset("observations", data=np.zeros(8))), "same shape"),
])
def test_every_validation_error_is_one_clear_line(tmp_path, break_it, message):
    p = tmp_path / "d.h5"
    _write(p)
    _edit(p, break_it)
    with pytest.raises(AiloError, match=message) as e:
        read_demos(p)
    assert "\n" not in str(e.value) and ":" in str(e.value)


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(AiloError, match="does not exist"):
        read_demos(tmp_path / "nope.h5")
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5 at all")
    with pytest.raises(AiloError, match="not a readable HDF5"):
        read_demos(bad)
    p = tmp_path / "trunc.h5"
    _write(p)
    p.write_bytes(p.read_bytes()[:200])
    with pytest.raises(AiloError, match="not a readable HDF5"):
        read_demos(p)


def test_writer_refuses_nan_and_leaves_nothing_behind(tmp_path):
    p = tmp_path / "d.h5"
    rng = np.random.default_rng(0)
    s = rng.standard_normal((4, 11))
    s[1, 2] = np.nan
    with pytest.raises(AiloError, match="NaN"):
        write_demos(p, s, s, task="hopper", mismatch="none", expert_return_mean=1.0, expert_return_std=0.0,
                    n_rollouts=1, seed=0)
    assert list(tmp_path.iterdir()) == []


def test_task_check(tmp_path):
    p = tmp_path / "d.h5"
    _write(p)
    d = read_demos(p)
    with pytest.raises(AiloError, match="recorded on task 'hopper'"):
        d.check_task("walker")
    with pytest.raises(AiloError, match="obs_dim"):
        d.check_task("hopper", 17)


def test_checkpoints_are_safe_and_validated(tmp_path):
    save_state(tmp_path, "x", {"a": np.arange(3.0), "b": {1: 2.0}, "c": "s"}, kind="checkpoint")
    back = load_state(tmp_path, "x", kind="checkpoint")
    assert back["b"] == {1: 2.0} and back["c"] == "s" and back["a"].tolist() == [0.0, 1.0, 2.0]
    with pytest.raises(AiloError, match="not a policy"):
        load_state(tmp_path, "x", kind="policy")
    (tmp_path / "x.json").write_text("{broken")
    with pytest.raises(AiloError, match="not valid JSON"):
        load_state(tmp_path, "x", kind="checkpoint")
    (tmp_path / "x.json").write_text('{"format": 1, "kind": "checkpoint", "state": {}}')
    (tmp_path / "x.safetensors").write_bytes(b"\x00" * 20)
    with pytest.raises(AiloError, match="corrupt"):
        load_state(tmp_path, "x", kind="checkpoint")


def test_the_scripted_grid_expert_gives_its_distinct_transitions_and_red_accepts_them(tmp_path):
    """The grid's expert repeats the same 5-step episode in every rollout: collect-expert's defaults draw
    from the distinct pairs (a draw from the 50 repeated steps held duplicates, which RED refuses)."""
    from ailo.red import REDConfig, pretrain_red
    from stages.collect_expert import collect_expert

    out = collect_expert("scripted:grid", tmp_path / "grid.h5")
    assert out["pool_transitions"] == 50 and out["distinct_transitions"] == out["transitions"] == 5
    d = read_demos(tmp_path / "grid.h5")
    assert len(np.unique(np.concatenate([d.observations, d.next_observations], 1), axis=0)) == 5
    pretrain_red(d, REDConfig(epochs=5, folds=5, ensemble=1))          # refused before: 3 distinct
    with pytest.raises(AiloError, match="distinct"):
        collect_expert("scripted:grid", tmp_path / "more.h5", transitions=6)
