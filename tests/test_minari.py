"""Minari both ways, through minari's own API: a dataset minari writes is read as demonstrations;
`ailo collect-expert --format minari` writes one that minari loads and ailo reads back."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

minari = pytest.importorskip("minari")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def _hopper_dataset(dataset_id: str, lengths=(30, 20, 25)):
    import gymnasium as gym
    from minari.data_collector import EpisodeBuffer

    env = gym.make("Hopper-v5")
    rng = np.random.default_rng(0)
    buffers = []
    for k, T in enumerate(lengths):
        obs, _ = env.reset(seed=k)
        o, a, r = [obs], [], []
        for _ in range(T):
            act = rng.uniform(-0.2, 0.2, 3).astype(np.float32)
            obs, rew, term, trunc, _ = env.step(act)
            o.append(obs)
            a.append(act)
            r.append(float(rew))
        buffers.append(EpisodeBuffer(id=k, observations=o, actions=a, rewards=r, terminations=[False] * T,
                                     truncations=[False] * (T - 1) + [True]))
    minari.create_dataset_from_buffers(dataset_id, buffers, env=env, algorithm_name="random")
    env.close()
    return buffers


def test_a_dataset_minari_wrote_is_read_as_transitions_that_never_span_episodes(minari_root):
    from ailo.demos import load_demos

    buffers = _hopper_dataset("test/hopper-random-v0")
    d = load_demos("test/hopper-random-v0", transitions=40, seed=3)
    assert d.task == "hopper" and len(d) == 40
    assert d.expert_return_mean == pytest.approx(np.mean([sum(b.rewards) for b in buffers]))
    pairs = {(tuple(np.round(o, 5)), tuple(np.round(o2, 5))) for b in buffers
             for o, o2 in zip(b.observations[:-1], b.observations[1:])}
    for o, o2 in zip(d.observations, d.next_observations):
        assert (tuple(np.round(o.astype(np.float64), 5)), tuple(np.round(o2.astype(np.float64), 5))) in pairs
    given = load_demos("test/hopper-random-v0", transitions=10, expert_return=3000.0)
    assert given.expert_return_mean == 3000.0
    from ailo.errors import AiloError

    with pytest.raises(AiloError, match="recorded on task 'hopper'"):
        load_demos("test/hopper-random-v0", task="walker")
    with pytest.raises(AiloError, match="which has 75"):
        load_demos("test/hopper-random-v0", transitions=1000)


def test_collect_expert_writes_a_minari_dataset_that_round_trips(minari_root, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT),
           "MINARI_DATASETS_PATH": str(minari_root)}

    def ailo(*args):
        p = subprocess.run([sys.executable, "-m", "ailo.cli.main", *map(str, args)], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-1500:]
        return p

    out = json.loads(ailo("collect-expert", "--expert", "scripted:grid", "--out", "ailo/grid-expert-v0", "--format",
                          "minari", "--rollouts", "3").stdout)
    assert out["format"] == "minari" and out["episodes"] == 3
    ds = minari.load_dataset("ailo/grid-expert-v0")
    assert ds.total_episodes == 3
    env_back = ds.recover_environment()
    assert env_back.spec.id == "ailo/GridWorld-v0"
    ep = next(ds.iterate_episodes())
    assert len(ep.observations) == len(ep.actions) + 1 and ep.terminations[-1]
    res = json.loads(ailo("pretrain-red", "--demos", "ailo/grid-expert-v0", "--out", tmp_path / "red", "--epochs", "30",
                          "--folds", "2", "--ensemble", "1", "--transitions", "15").stdout)
    assert res["task"] == "grid" and res["transitions"] == 15
    from ailo.demos import load_demos

    d = load_demos("ailo/grid-expert-v0", transitions=5)
    assert d.expert_return_mean == pytest.approx(1.0)                 # the scripted expert reaches the goal
