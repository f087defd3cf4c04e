"""The DVC pipeline in a temporary copy of the repository, on a tiny params file: every stage runs,
a second repro runs nothing, one changed training setting reruns only what depends on it, and the
report's numbers are the runs' own."""

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "task": "hopper", "workers": 1,
    "expert": {"seed": 0, "steps": 512, "n_envs": 2, "n_steps": 128, "minibatch": 64, "epochs": 1, "lr": 0.0003,
               "eval_every": 1, "eval_episodes": 1},
    "collect": {"transitions": 20, "rollouts": 2, "seed": 0},
    "red": {"epochs": 20, "ensemble": 1, "seed": 0},
    "train": {"algos": ["ailo", "gaifo"], "mismatches": ["heavy"], "seeds": [0], "steps": 4096, "eval_every": 4},
    "evaluate": {"episodes": 1},
}


def _dvc():
    exe = Path(sys.executable).parent / "dvc"
    if not exe.exists():
        pytest.skip("dvc is not installed (pip install -e .[pipeline])")
    return str(exe)


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    dvc = _dvc()
    d = tmp_path_factory.mktemp("repo")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    files += subprocess.run(["git", "ls-files", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.split()
    for f in files:
        if f.startswith(("results/", ".git")) or not (ROOT / f).is_file():
            continue
        (d / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, d / f)
    # TINY's n_envs x n_steps must hold the minibatch: the expert's options come from params.yaml
    (d / "params.yaml").write_text(yaml.safe_dump(TINY))
    # the train stage's PPO settings are the library's; tiny rollouts for the test
    text = (d / "dvc.yaml").read_text().replace("--steps ${train.steps}", "--steps ${train.steps} --n-envs 2 "
                                                "--n-steps 128 --epochs 1 --final-eval-episodes 1")
    (d / "dvc.yaml").write_text(text)
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "DVC_NO_ANALYTICS": "1",
           "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    subprocess.run([dvc, "init", "-q", "--no-scm", "-f"], cwd=d, env=env, check=True, capture_output=True)
    return d, dvc, env


def _repro(repo):
    d, dvc, env = repo
    p = subprocess.run([dvc, "repro"], cwd=d, env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, (p.stdout[-3000:], p.stderr[-3000:])
    return {line.split("'")[1] for line in p.stdout.splitlines() if line.startswith("Running stage")}


def test_repro_runs_every_stage_then_nothing_then_only_what_a_change_touches(repo):
    d, _, _ = repo
    ran = _repro(repo)
    assert ran == {"train_expert", "expert_metrics", "collect_expert", "pretrain_red", "train@ailo-heavy-0",
                   "train@gaifo-heavy-0", "evaluate@ailo-heavy-0", "evaluate@gaifo-heavy-0", "report"}, ran
    assert _repro(repo) == set()
    params = yaml.safe_load((d / "params.yaml").read_text())
    params["train"]["eval_every"] = 2
    (d / "params.yaml").write_text(yaml.safe_dump(params))
    assert _repro(repo) == {"train@ailo-heavy-0", "train@gaifo-heavy-0", "evaluate@ailo-heavy-0",
                            "evaluate@gaifo-heavy-0", "report"}

    # the report's numbers are the runs' own
    rows = {r["algo"]: r for r in csv.DictReader((d / "data" / "report" / "runs.csv").open())}
    for algo in ("ailo", "gaifo"):
        m = json.loads((d / "data" / "runs" / "hopper" / f"{algo}-heavy-s0" / "metrics.json").read_text())
        assert float(rows[algo]["final_normalized"]) == pytest.approx(m["final_eval_normalized"], rel=1e-9)
        assert float(rows[algo]["final_forward"]) == pytest.approx(m["final_eval_forward"], rel=1e-9)
        flat = json.loads((d / "data" / "metrics" / f"{algo}-heavy-s0.json").read_text())
        assert set(flat) == {"return", "return_std", "normalized", "forward", "only_survives", "length"}
    expert = json.loads((d / "data" / "metrics" / "expert.json").read_text())
    assert set(expert) == {"return", "return_std", "forward", "only_survives", "length"}
    assert len(list((d / "data" / "report" / "curves").glob("*.csv"))) == 2
