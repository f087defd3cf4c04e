"""Seeded short runs of every algorithm reproduce pinned metrics and weights.

A refactor that keeps the algorithms' arithmetic leaves these numbers unchanged; a change to what
an algorithm computes moves them, and then the pins are regenerated on purpose, in the same
commit as the change:

    python tests/test_pinned.py --update

The comparison allows a relative 1e-4 (other CPUs may round BLAS kernels differently); on the
machine that wrote the pins the numbers are identical (``max_rel_diff`` prints 0).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
PINS = HERE / "pinned_metrics.json"
ALGOS = ("rl", "gaifo", "vail", "bco", "i2l", "ailo")
SKIP = ("_time",)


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


def _close(a, b, path: str, diffs: list) -> None:
    if isinstance(a, dict):
        # a new metric column may appear; every pinned one must be there, with its value
        assert isinstance(b, dict) and a.keys() <= b.keys(), (path, sorted(set(a) - set(b)))
        for k in a:
            _close(a[k], b[k], f"{path}.{k}", diffs)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]", diffs)
    elif isinstance(a, float):
        if math.isnan(a):
            assert isinstance(b, float) and math.isnan(b), path
            return
        diffs.append(abs(a - b) / max(abs(a), 1e-8))
        assert b == pytest.approx(a, rel=1e-4, abs=1e-7), (path, a, b)
    elif isinstance(a, str):
        pass      # the weights' digest: equal on the pinning machine, not required elsewhere
    else:
        assert a == b, (path, a, b)


@pytest.mark.parametrize("algo", ALGOS)
def test_seeded_run_matches_its_pins(algo):
    pins = json.loads(PINS.read_text())
    got = json.loads(json.dumps(pinned_run(algo)))
    diffs: list = []
    _close(pins[algo], got, algo, diffs)
    print(f"{algo}: max_rel_diff {max(diffs):.3g}, weights digest equal: {pins[algo]['policy_sha256'] == got['policy_sha256']}")


if __name__ == "__main__":
    if "--update" not in sys.argv:
        raise SystemExit("usage: python tests/test_pinned.py --update")
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    PINS.write_text(json.dumps({a: pinned_run(a) for a in ALGOS}, indent=1) + "\n")
    print(f"wrote {PINS}")
