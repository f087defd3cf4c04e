"""Seeded short runs of every algorithm reproduce pinned metrics and weights.

A refactor that keeps the algorithms' arithmetic leaves these numbers unchanged; a change to what
an algorithm computes moves them, and then the pins are regenerated on purpose, in the same
commit as the change:

    python tests/test_pinned.py --update

Each run is a subprocess with the numerical libraries held to one code path whatever the CPU
(``NUMERICS``: PyTorch's kernels without SIMD dispatch, MKL's conditional numerical
reproducibility, oneDNN at SSE4.1), so that an AVX-512 machine rounds as an AVX2 one does. A
fingerprint of those libraries' arithmetic (:func:`fingerprint`) is pinned beside the runs. Where
it matches, every pinned number must match to a relative 1e-4 (on the machine that wrote the
pins, exactly: ``max_rel_diff`` prints 0). Where it differs, the arithmetic itself rounds
otherwise there, a seeded run drifts chaotically by its third iteration (an evaluation episode
a few steps longer), and only the first iteration is held to a relative 1e-3 (absolute 1e-6 for
numbers near 0, such as PPO's surrogate loss).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
PINS = HERE / "pinned_metrics.json"
ALGOS = ("rl", "gaifo", "vail", "bco", "i2l", "ailo")
SKIP = ("_time",)
NUMERICS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE", "ONEDNN_MAX_CPU_ISA": "SSE41",
            "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MUJOCO_GL": "egl"}


def fingerprint() -> str:
    """A digest of the arithmetic the pinned runs rest on: PyTorch's matmul, tanh, exp and Adam,
    NumPy's transcendental functions, and MuJoCo's Hopper step."""
    import gymnasium as gym
    import numpy as np
    import torch

    torch.manual_seed(0)
    x = torch.randn(64, 17)
    net = torch.nn.Sequential(torch.nn.Linear(17, 64), torch.nn.Tanh(), torch.nn.Linear(64, 3))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    for _ in range(3):
        loss = net(x).exp().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    v = np.random.default_rng(0).standard_normal(1000)
    env = gym.make("Hopper-v5")
    obs, _ = env.reset(seed=0)
    traj = [obs]
    for i in range(50):
        traj.append(env.step(np.tanh(v[3 * i:3 * i + 3]))[0])
    env.close()
    h = hashlib.sha256(b"".join(p.detach().numpy().tobytes() for p in net.parameters()))
    for arr in (np.exp(v), np.log1p(np.abs(v)), np.tanh(v), np.array(traj)):
        h.update(arr.tobytes())
    return h.hexdigest()


def pinned_run(algo: str) -> dict:
    """Three iterations of ``algo`` on Hopper heavy with the tiny config and synthetic demos."""
    sys.path.insert(0, str(HERE))
    from conftest import synthetic_hopper, tiny_config

    from ailo.trainer import Trainer

    demos, red = synthetic_hopper()
    tr = Trainer(tiny_config(algo, mismatch="heavy", iterations=3, eval_every=3), demos=demos, red=red)
    try:
        tr.run()
        rows = [{k: v for k, v in r.items() if not k.endswith(SKIP)} for r in tr.rows]
        weights = {k: float(v.double().sum()) for k, v in tr.ppo.policy.state_dict().items()}
        digest = hashlib.sha256(b"".join(v.detach().numpy().tobytes() for v in tr.ppo.policy.state_dict().values()))
        return {"rows": rows, "policy_weight_sums": weights, "policy_sha256": digest.hexdigest()}
    finally:
        tr.close()


def _close(a, b, path: str, diffs: list, rel: float = 1e-4, abs_: float = 1e-7) -> None:
    if isinstance(a, dict):
        # a new metric column may appear; every pinned one must be there, with its value
        assert isinstance(b, dict) and a.keys() <= b.keys(), (path, sorted(set(a) - set(b)))
        for k in a:
            _close(a[k], b[k], f"{path}.{k}", diffs, rel, abs_)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]", diffs, rel, abs_)
    elif isinstance(a, float):
        if math.isnan(a):
            assert isinstance(b, float) and math.isnan(b), path
            return
        diffs.append(abs(a - b) / max(abs(a), 1e-8))
        assert b == pytest.approx(a, rel=rel, abs=abs_), (path, a, b)
    elif isinstance(a, str):
        pass      # the weights' digest: equal on the pinning machine, not required elsewhere
    else:
        assert a == b, (path, a, b)


def isolated(*args: str) -> dict:
    """This file's ``--emit`` output, run in a fresh process under ``NUMERICS``."""
    out = subprocess.run([sys.executable, __file__, "--emit", *args], env={**os.environ, **NUMERICS},
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def same_arithmetic() -> bool:
    return isolated("fingerprint")["fingerprint"] == json.loads(PINS.read_text())["fingerprint"]


@pytest.mark.parametrize("algo", ALGOS)
def test_seeded_run_matches_its_pins(algo, same_arithmetic):
    pinned, got = json.loads(PINS.read_text())[algo], isolated(algo)[algo]
    diffs: list = []
    if same_arithmetic:
        _close(pinned, got, algo, diffs)
    else:
        _close(pinned["rows"][0], got["rows"][0], f"{algo}.rows[0]", diffs, rel=1e-3, abs_=1e-6)
    print(f"{algo}: same arithmetic as the pins: {same_arithmetic}, max_rel_diff {max(diffs):.3g}, "
          f"weights digest equal: {pinned['policy_sha256'] == got['policy_sha256']}")


def _emit(args: list) -> dict:
    import torch

    torch.set_num_threads(1)
    return {a: (fingerprint() if a == "fingerprint" else pinned_run(a)) for a in args}


if __name__ == "__main__":
    if sys.argv[1:2] == ["--emit"]:
        print(json.dumps(_emit(sys.argv[2:])))
    elif sys.argv[1:] == ["--update"]:
        PINS.write_text(json.dumps(isolated("fingerprint", *ALGOS), indent=1) + "\n")
        print(f"wrote {PINS}")
    else:
        raise SystemExit("usage: python tests/test_pinned.py --update")
