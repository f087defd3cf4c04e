"""`ailo sweep` against a real Ray cluster (`ray start --head --num-cpus 2`, through --address): a
2-run grid runs, a rerun skips both, a run whose sweep was killed mid-way resumes from its checkpoint."""

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("ray")
    ray_exe = Path(sys.executable).parent / "ray"
    if not ray_exe.exists():
        pytest.skip("the ray command is not installed")
    # Ray's socket paths must stay under 107 bytes: pytest's numbered base folder (and xdist's worker
    # folder) can push them past it, so the cluster gets a short folder of its own under /tmp.
    tmp = Path(tempfile.mkdtemp(prefix="ailo-ray-", dir="/tmp"))
    (tmp / "token").write_text(secrets.token_hex(32) + "\n")     # Ray's token authentication, as on a real cluster
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT),
           "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_TOKEN_PATH": str(tmp / "token")}
    # a port free now rather than a fixed one, so a cluster left behind by a killed run cannot take it
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = subprocess.run([str(ray_exe), "start", "--head", "--num-cpus", "2", "--include-dashboard=false",
                            "--temp-dir", str(tmp / "r"), "--port", str(port)], env=env, capture_output=True,
                           text=True, timeout=120)
    assert start.returncode == 0, start.stderr[-2000:]
    yield f"127.0.0.1:{port}", env
    subprocess.run([str(ray_exe), "stop", "--force"], env=env, capture_output=True, timeout=120)
    shutil.rmtree(tmp, ignore_errors=True)


def _grid(tmp_path, steps):
    from ailo.demos import write_demos
    from conftest import synthetic_hopper

    demos, _ = synthetic_hopper()
    write_demos(tmp_path / "d.h5", demos.observations, demos.next_observations, task="hopper", mismatch="none",
                expert_return_mean=3000.0, expert_return_std=1.0, n_rollouts=1, seed=0)
    grid = {"runs": "runs", "steps": steps, "eval_every": 0, "tasks": {"hopper": {"demos": "d.h5"}},
            "mismatches": ["heavy"], "algos": ["gaifo"], "seeds": [0, 1],
            "ppo": {"n_envs": 2, "n_steps": 64, "epochs": 1}}
    (tmp_path / "grid.yaml").write_text(yaml.safe_dump(grid))
    return tmp_path / "grid.yaml"


def test_a_grid_runs_then_skips_then_resumes_a_killed_run(cluster, tmp_path):
    address, env = cluster
    grid = _grid(tmp_path, steps=128 * 40)
    cmd = [sys.executable, "-m", "ailo.cli.main", "sweep", str(grid), "--address", address]
    # a sweep killed once both runs have a checkpoint (every 10 of their 40 iterations)
    p = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = [tmp_path / "runs" / "hopper" / f"gaifo-heavy-s{s}" / "checkpoint" / "trainer.json" for s in (0, 1)]
    t0 = time.time()
    # generous: on a loaded 2-core machine the cluster's first runs can take minutes to reach a checkpoint
    while not all(c.exists() for c in ck) and time.time() - t0 < 900 and p.poll() is None:
        time.sleep(0.5)
    had_checkpoints = all(c.exists() for c in ck)
    killed = p.poll() is None
    if killed:
        p.send_signal(signal.SIGKILL)
    p.wait()
    assert killed, "the sweep finished before both runs had a checkpoint"
    assert had_checkpoints, f"the runs had no checkpoint {time.time() - t0:.0f} s after the sweep started"
    out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    status = json.loads(out.stdout)["by_status"]
    assert status == {"resumed": 2}, out.stderr
    for s in (0, 1):
        m = json.loads((tmp_path / "runs" / "hopper" / f"gaifo-heavy-s{s}" / "metrics.json").read_text())
        assert m["iterations"] == 40 and m["seed"] == s
    again = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert json.loads(again.stdout)["by_status"] == {"done before": 2}
    bad = subprocess.run([sys.executable, "-m", "ailo.cli.main", "sweep", str(tmp_path / "nope.yaml")], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "does not exist" in bad.stderr and "Traceback" not in bad.stderr
