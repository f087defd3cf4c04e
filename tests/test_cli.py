"""The command line end to end on tiny budgets, and its error contract (one line, exit 2)."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def ailo(*args, cwd, ok=True):
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    p = subprocess.run([sys.executable, "-m", "ailo.cli.main", *map(str, args)], cwd=cwd, env={**env, "PYTHONPATH": str(ROOT)},
                       capture_output=True, text=True, timeout=600)
    if ok:
        assert p.returncode == 0, p.stderr[-2000:]
    return p


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    d = tmp_path_factory.mktemp("pipe")
    tiny = ["--n-envs", "2", "--n-steps", "128", "--minibatch", "64", "--epochs", "1", "--no-progress"]
    ailo("train-expert", "--task", "hopper", "--out", d / "expert", "--steps", "512", "--eval-every", "2",
         "--eval-episodes", "2", *tiny, cwd=d)
    ailo("collect-expert", "--expert", d / "expert", "--out", d / "demos.h5", "--rollouts", "3", "--transitions", "20",
         cwd=d)
    ailo("pretrain-red", "--demos", d / "demos.h5", "--out", d / "red", "--epochs", "50", "--folds", "2",
         "--ensemble", "1", cwd=d)
    return d, tiny


def test_pipeline_end_to_end(pipeline):
    d, tiny = pipeline
    for f in ("policy/policy.json", "policy/policy.safetensors", "best_policy/policy.json", "metrics.json",
              "curve.csv", "config.json", "checkpoint/trainer.json"):
        assert (d / "expert" / f).exists(), f
    assert not (d / "MUJOCO_LOG.TXT").exists()
    ev = json.loads(ailo("evaluate", "--policy", d / "expert", "--mismatch", "heavy", "--episodes", "2",
                         "--demos", d / "demos.h5", cwd=d).stdout)
    assert ev["mismatch"] == "heavy:2" and ev["episodes"] == 2 and "normalized_return" in ev
    chk = ailo("red-check", "--red", d / "red", "--demos", d / "demos.h5", cwd=d)
    assert len(json.loads(chk.stdout)["noise_table"]) == 5
    out = json.loads(ailo("train", "--algo", "ailo", "--task", "hopper", "--mismatch", "drag", "--demos", d / "demos.h5",
                          "--red", d / "red", "--out", d / "ailo", "--steps", "256", "--eval-every", "0",
                          "--final-eval-episodes", "2", *tiny, cwd=d).stdout)
    assert out["algo"] == "ailo" and "final_advisor_normalized" in out and "final_eval_normalized" in out
    assert (d / "ailo" / "advisor" / "policy.json").exists()
    import mujoco
    import torch

    from ailo.demos import cpu_name

    versions = json.loads((d / "ailo" / "config.json").read_text())["library_versions"]
    assert versions["mujoco"] == mujoco.__version__ and versions["torch"] == torch.__version__
    # and the machine: another CPU kind need not repeat a seeded run bit for bit
    assert versions["cpu"] == cpu_name() and versions["cpu"] not in ("", "unknown")
    assert versions["cores"] == str(os.cpu_count())


@pytest.mark.parametrize("args, message", [
    (["describe", "--task", "pong"], "unknown task 'pong'"),
    (["describe", "--task", "hopper", "--mismatch", "wobbly"], "unknown mismatch 'wobbly'"),
    (["train", "--algo", "dagger", "--task", "hopper", "--mismatch", "heavy", "--out", "x"], "unknown algorithm"),
    (["train", "--algo", "ailo", "--task", "hopper", "--mismatch", "heavy", "--out", "x"], "pass --demos"),
    (["train", "--algo", "rl", "--task", "hopper", "--mismatch", "heavy", "--out", "x", "--param", "foo=1"],
     "unknown setting 'foo'"),
    (["collect-expert", "--expert", "missing_dir", "--out", "d.h5"], "does not exist"),
    (["evaluate", "--policy", "missing_dir"], "does not exist"),
    (["pretrain-red", "--demos", "missing.h5", "--out", "r"], "does not exist"),
    (["red-check", "--red", "missing", "--demos", "missing.h5"], "does not exist"),
    (["train", "--algo", "rl", "--task", "hopper", "--mismatch", "heavy", "--out", "x", "--ppo", "lr"], "KEY=VALUE"),
    (["train", "--algo", "rl", "--task", "hopper", "--mismatch", "heavy", "--out", "x", "--steps", "-5"], "steps"),
])
def test_bad_input_is_one_line_exit_2_and_no_traceback(tmp_path, args, message):
    p = ailo(*args, cwd=tmp_path, ok=False)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert message in p.stderr, p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "x").exists() and not (tmp_path / "r").exists() and not (tmp_path / "d.h5").exists()


def test_corrupt_inputs_exit_2(tmp_path, pipeline):
    d, tiny = pipeline
    (tmp_path / "bad.h5").write_bytes(b"garbage")
    p = ailo("train", "--algo", "gaifo", "--task", "hopper", "--mismatch", "heavy", "--demos", tmp_path / "bad.h5",
             "--out", tmp_path / "run", cwd=tmp_path, ok=False)
    assert p.returncode == 2 and "not a readable HDF5" in p.stderr and not (tmp_path / "run").exists()
    p = ailo("train", "--algo", "ailo", "--task", "walker", "--mismatch", "heavy", "--demos", d / "demos.h5",
             "--red", d / "red", "--out", tmp_path / "run", cwd=tmp_path, ok=False)
    assert p.returncode == 2 and "recorded on task 'hopper'" in p.stderr
    p = ailo("evaluate", "--policy", d / "red", cwd=tmp_path, ok=False)   # a RED folder is not a policy
    assert p.returncode == 2 and "policy" in p.stderr and "Traceback" not in p.stderr
    p = ailo("train", "--algo", "rl", "--task", "hopper", "--mismatch", "light", "--out", d / "expert", "--resume",
             "--steps", "512", *tiny, cwd=tmp_path, ok=False)
    assert p.returncode == 2 and "checkpoint was written with mismatch=" in p.stderr


def test_scoped_params_apply_to_their_algorithm_only():
    from ailo.stages.train import scoped_params

    p = {"gp-coef": "5", "ailo.advisor-lr": "1e-3", "vail.i-c": "0.5"}
    assert scoped_params("ailo", p) == {"gp-coef": "5", "advisor-lr": "1e-3"}
    assert scoped_params("gaifo", p) == {"gp-coef": "5"}


def test_optional_settings_are_typed():
    from ailo.algorithms.base import build_params
    from ailo.errors import AiloError
    from ailo.ppo import PPOConfig

    cfg = build_params(PPOConfig, {"target-kl": "0.02", "entropy-target": "-2"})
    assert cfg.target_kl == 0.02 and cfg.entropy_target == -2.0
    assert build_params(PPOConfig, {"target-kl": "none"}).target_kl is None
    with pytest.raises(AiloError, match="target-kl"):
        build_params(PPOConfig, {"target-kl": "abc"})


def test_report_writes_table_and_curves_and_keeps_other_files(pipeline, tmp_path):
    d, tiny = pipeline
    out = tmp_path / "rep"
    out.mkdir()
    (out / "COMMAND.md").write_text("keep me")
    ailo("train", "--algo", "rl", "--task", "hopper", "--mismatch", "heavy", "--demos", d / "demos.h5",
         "--out", tmp_path / "rl", "--steps", "256", "--eval-every", "0", "--final-eval-episodes", "1", *tiny, cwd=tmp_path)
    p = ailo("report", tmp_path / "rl", "--out", out, cwd=tmp_path, ok=False)    # a folder ailo did not write
    assert p.returncode == 2 and "--force" in p.stderr and sorted(x.name for x in out.iterdir()) == ["COMMAND.md"]
    ailo("report", tmp_path / "rl", "--out", out, "--force", cwd=tmp_path)
    ailo("report", tmp_path / "rl", "--out", out, cwd=tmp_path)                   # now it is a report folder
    assert (out / "COMMAND.md").read_text() == "keep me"
    assert "| hopper | heavy:2 | rl | 1 |" in (out / "report.md").read_text()
    assert len(list((out / "curves").glob("*.csv"))) == 1
    assert (out / "curves_hopper_heavy-2.png").stat().st_size > 1000 and (out / "table.csv").exists()


def _fake_run(folder: Path, seed: int, evals: list[float], lr: float | None = None, forward: float = 500.0,
              algo: str = "gaifo") -> Path:
    folder.mkdir(parents=True)
    if lr is not None:
        (folder / "config.json").write_text(json.dumps({
            "train": {"steps": 7000, "seed": seed, "ppo": {"lr": lr, "env_workers": seed + 1}},
            "algo_params": {"gp_coef": 10.0}}))
    rows = ["iteration,env_steps,eval_normalized,eval_return"] + [f"{i},{1000 * (i + 1)},{v},{1000 * v}"
                                                                  for i, v in enumerate(evals)]
    (folder / "curve.csv").write_text("\n".join(rows) + "\n")
    (folder / "metrics.json").write_text(json.dumps({
        "task": "hopper", "mismatch": "heavy:2", "algo": algo, "seed": seed, "env_steps": 1000 * len(evals),
        "expert_return_mean": 1000.0, "final_eval_normalized": evals[-1], "final_eval_return": 1000 * evals[-1],
        "final_eval_forward": forward, "final_eval_standing": float(forward < 0.1 * 1000 * evals[-1])}))
    return folder


def test_report_averages_seeds_and_the_last_evaluations_with_sample_std(tmp_path):
    from ailo.stages.report import report

    a = _fake_run(tmp_path / "a", 0, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])  # last 5: 0.2..0.6 -> 0.4
    b = _fake_run(tmp_path / "b", 1, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], forward=5.0)  # last 5: 0.2; stands
    summary = report([a, b, a], tmp_path / "rep")           # a run passed twice counts once
    (row,) = summary["rows"]
    assert row["seeds"] == 2 and row["seed_list"] == [0, 1]
    table = list(csv.DictReader((tmp_path / "rep" / "table.csv").open()))
    assert float(table[0]["final_normalized_mean"]) == pytest.approx(0.8)
    assert float(table[0]["final_normalized_std"]) == pytest.approx(np.std([0.6, 1.0], ddof=1))
    assert float(table[0]["last5_normalized_mean"]) == pytest.approx(0.3)
    assert float(table[0]["final_return_mean"]) == pytest.approx(800.0) and table[0]["only_survives"] == "1"
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "0.80 ± 0.28" in md and "1 of 2" in md and "1,000" in md
    per_run = list(csv.DictReader((tmp_path / "rep" / "runs.csv").open()))
    assert [r["last5_normalized"] for r in per_run] == ["0.4", "0.2"]
    curve = list(csv.DictReader((tmp_path / "rep" / "curves" / "hopper_heavy-2_gaifo_s1.csv").open()))
    assert len(curve) == 7 and curve[-1]["eval_normalized"] == "1.0"


def test_report_gives_small_returns_their_decimals(tmp_path):
    """A task whose expert returns 1 (the grid's success) keeps two decimals in the return column."""
    from ailo.stages.report import report

    runs = []
    for seed, success in ((0, 0.0), (1, 1.0)):
        f = _fake_run(tmp_path / f"g{seed}", seed, [success])
        m = json.loads((f / "metrics.json").read_text())
        m.update(task="grid", mismatch="nodiag", expert_return_mean=1.0, final_eval_return=success)
        (f / "metrics.json").write_text(json.dumps(m))
        runs.append(f)
    report(runs, tmp_path / "rep")
    row = [ln for ln in (tmp_path / "rep" / "report.md").read_text().splitlines() if ln.startswith("| grid")]
    assert row and "| 0.50 ± 0.71 | 0.50 ± 0.71 |" in row[0]


def test_report_refuses_two_runs_of_one_setting_and_seed_and_corrupt_metrics(tmp_path):
    from ailo.errors import AiloError
    from ailo.stages.report import report

    a = _fake_run(tmp_path / "a", 0, [0.2])
    b = _fake_run(tmp_path / "b", 0, [0.4])
    with pytest.raises(AiloError, match="same setting and seed"):
        report([a, b], tmp_path / "rep")
    (b / "metrics.json").write_text("{not json")
    with pytest.raises(AiloError, match="corrupt"):
        report([b], tmp_path / "rep")
    assert not (tmp_path / "rep").exists()


def test_report_never_averages_runs_whose_settings_differ_by_more_than_the_seed(tmp_path):
    from ailo.stages.report import report

    a = _fake_run(tmp_path / "a", 0, [0.2], lr=1e-4)
    b = _fake_run(tmp_path / "b", 1, [0.4], lr=1e-4)   # another seed (and env_workers, which changes nothing)
    c = _fake_run(tmp_path / "c", 0, [0.9], lr=3e-4)
    rows = {r["algo"]: r for r in report([a, b, c], tmp_path / "rep")["rows"]}
    assert set(rows) == {"gaifo (ppo.lr=0.0001)", "gaifo (ppo.lr=0.0003)"}
    assert rows["gaifo (ppo.lr=0.0001)"]["seeds"] == 2 and rows["gaifo (ppo.lr=0.0003)"]["seeds"] == 1
    (row,) = report([a, b], tmp_path / "rep2")["rows"]    # one variant: no label
    assert row["algo"] == "gaifo" and row["seeds"] == 2


def test_a_report_names_its_runs_library_versions_and_flags_runs_under_other_ones(tmp_path):
    from ailo.errors import AiloError
    from ailo.stages.report import report

    def run(name, seed, mujoco):
        folder = _fake_run(tmp_path / name, seed, [0.5], lr=3e-4)
        conf = json.loads((folder / "config.json").read_text())
        if mujoco:
            conf["library_versions"] = {"mujoco": mujoco, "torch": "2.13.0"}
        (folder / "config.json").write_text(json.dumps(conf))
        return folder

    a, b = run("a", 0, "4.0.1"), run("b", 1, "4.0.1")
    report([a, b], tmp_path / "same")
    assert "Library versions: mujoco 4.0.1, torch 2.13.0 (every run that recorded them)." in \
        (tmp_path / "same" / "report.md").read_text()
    c, old = run("c", 2, "4.2.0"), run("old", 3, None)
    report([a, b, c, old], tmp_path / "mixed")
    md = (tmp_path / "mixed" / "report.md").read_text()
    assert ("**Runs differ in library versions**: mujoco 4.0.1 (2 runs); mujoco 4.2.0 (1 run); the same "
            "elsewhere: torch 2.13.0; not recorded by 1 of 4 runs.") in md
    report([tmp_path / "mixed"], tmp_path / "reread")          # a report read back keeps each run's versions
    assert (tmp_path / "reread" / "report.md").read_text() == md
    report([old], tmp_path / "none")
    assert "Library versions: not recorded by these runs." in (tmp_path / "none" / "report.md").read_text()
    # runs on two CPU kinds are flagged as runs under two library versions are
    for folder, cpu in ((a, "AMD EPYC"), (b, "Intel Xeon")):
        conf = json.loads((folder / "config.json").read_text())
        conf["library_versions"]["cpu"] = cpu
        (folder / "config.json").write_text(json.dumps(conf))
    report([a, b], tmp_path / "cpus")
    assert ("**Runs differ in library versions**: cpu AMD EPYC (1 run); cpu Intel Xeon (1 run); the same "
            "elsewhere: mujoco 4.0.1, torch 2.13.0.") in (tmp_path / "cpus" / "report.md").read_text()
    rows = list(csv.DictReader((tmp_path / "mixed" / "runs.csv").open()))
    rows[0]["versions"] = "[not, json"
    with (tmp_path / "mixed" / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(AiloError, match="corrupt versions"):
        report([tmp_path / "mixed"], tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_a_run_written_before_a_setting_existed_is_averaged_with_runs_at_its_before_value(tmp_path):
    from ailo.stages.report import report

    def run(name, seed, params):
        folder = _fake_run(tmp_path / name, seed, [0.5], lr=3e-4, algo="ailo")
        conf = json.loads((folder / "config.json").read_text())
        conf["train"]["algo"], conf["algo_params"] = "ailo", params
        (folder / "config.json").write_text(json.dumps(conf))
        return folder

    old = run("old", 0, {"gp_coef": 10.0})                        # before the model-* settings
    new = run("new", 1, {"gp_coef": 10.0, "model_hidden": [128, 128], "model_lr": 1e-3, "model_epochs": 5})
    other = run("other", 2, {"gp_coef": 10.0, "model_hidden": [128, 128], "model_lr": 5e-3, "model_epochs": 5})
    rows = {r["algo"]: r["seeds"] for r in report([old, new, other], tmp_path / "rep")["rows"]}
    assert rows == {"ailo (model-lr=0.001)": 2, "ailo (model-lr=0.005)": 1}


def test_a_report_given_as_input_merges_its_runs_as_if_their_folders_were_given(tmp_path):
    import shutil

    from ailo.errors import AiloError
    from ailo.stages.report import report

    a = _fake_run(tmp_path / "a", 0, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6], lr=3e-4)
    b = _fake_run(tmp_path / "b", 1, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], lr=3e-4, forward=5.0)
    c = _fake_run(tmp_path / "c", 2, [0.3, 0.2], lr=3e-4)
    v = _fake_run(tmp_path / "v", 0, [0.9], lr=1e-4)                     # another variant: its own row
    report([a, b, v], tmp_path / "old")
    for x in (a, b, v):
        shutil.rmtree(x)                                                 # the run folders are gone
    report([tmp_path / "old", c], tmp_path / "merged")
    direct_runs = [_fake_run(tmp_path / "d" / n, s, e, lr=lr) for n, s, e, lr in
                   (("a", 0, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6], 3e-4), ("c", 2, [0.3, 0.2], 3e-4), ("v", 0, [0.9], 1e-4))]
    direct_runs.insert(1, _fake_run(tmp_path / "d" / "b", 1, [0.0] * 6 + [1.0], lr=3e-4, forward=5.0))
    report(direct_runs, tmp_path / "direct")
    assert (tmp_path / "merged" / "table.csv").read_text() == (tmp_path / "direct" / "table.csv").read_text()
    merged = list(csv.DictReader((tmp_path / "merged" / "runs.csv").open()))
    direct = list(csv.DictReader((tmp_path / "direct" / "runs.csv").open()))
    assert [{k: x for k, x in r.items() if k != "folder"} for r in merged] == \
           [{k: x for k, x in r.items() if k != "folder"} for r in direct]
    assert sorted(r["folder"] for r in merged) == [str(tmp_path / n) for n in "abcv"]     # where they were run
    assert sorted(p.name for p in (tmp_path / "merged" / "curves").iterdir()) == \
           sorted(p.name for p in (tmp_path / "direct" / "curves").iterdir())
    report([tmp_path / "old"], tmp_path / "reread")                      # a report alone: the same files back
    for f in ("table.csv", "runs.csv", "summary.json", "report.md", "curves/hopper_heavy-2_gaifo__ppo.lr_0.0003_s1.csv"):
        assert (tmp_path / "reread" / f).read_text() == (tmp_path / "old" / f).read_text()
    c2 = _fake_run(tmp_path / "c2", 1, [0.5], lr=3e-4)                   # seed 1 is in the old report already
    with pytest.raises(AiloError, match="same setting and seed"):
        report([tmp_path / "old", c2], tmp_path / "rep3")
    bad = tmp_path / "old" / "curves" / "hopper_heavy-2_gaifo__ppo.lr_0.0003_s1.csv"
    bad.write_bytes(b"\xff\xfe\x00broken")
    with pytest.raises(AiloError, match="corrupt"):
        report([tmp_path / "old"], tmp_path / "rep4")
    bad.unlink()
    with pytest.raises(AiloError, match="not in curves/"):
        report([tmp_path / "old"], tmp_path / "rep4")
    rows = list(csv.DictReader((tmp_path / "old" / "runs.csv").open()))
    for drop in ("mismatch", "folder"):                                  # a column lost, or a value emptied
        cut = tmp_path / f"cut_{drop}"
        shutil.copytree(tmp_path / "old", cut)
        with (cut / "runs.csv").open("w", newline="") as fh:
            keys = [k for k in rows[0] if k != drop] if drop == "mismatch" else list(rows[0])
            w = csv.DictWriter(fh, keys, extrasaction="ignore")
            w.writeheader()
            w.writerows([{**r, "folder": ""} if drop == "folder" else r for r in rows])
        with pytest.raises(AiloError, match=f"row without '{drop}'"):
            report([cut], tmp_path / "rep4")
    assert not (tmp_path / "rep3").exists() and not (tmp_path / "rep4").exists()


def test_a_merged_report_keeps_its_runs_settings_so_a_variant_it_never_varied_is_not_averaged_in(tmp_path):
    import shutil

    from ailo.errors import AiloError
    from ailo.stages.report import report

    old = [_fake_run(tmp_path / f"o{s}", s, [0.2, 0.4], lr=3e-4) for s in (0, 1)]   # one variant: no label
    report(old, tmp_path / "old")
    new = _fake_run(tmp_path / "n", 2, [0.9], lr=1e-4)                             # another lr, another seed
    report([tmp_path / "old", new], tmp_path / "merged")
    table = {r["algo"]: r for r in csv.DictReader((tmp_path / "merged" / "table.csv").open())}
    assert set(table) == {"gaifo (ppo.lr=0.0003)", "gaifo (ppo.lr=0.0001)"}
    assert table["gaifo (ppo.lr=0.0003)"]["seeds"] == "2" and table["gaifo (ppo.lr=0.0001)"]["seeds"] == "1"
    # a report from before runs.csv kept the settings: its runs count as matching (the documented limit)
    rows = list(csv.DictReader((tmp_path / "old" / "runs.csv").open()))
    legacy = tmp_path / "legacy"
    shutil.copytree(tmp_path / "old", legacy)
    with (legacy / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, [k for k in rows[0] if k != "settings"], extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    report([legacy, new], tmp_path / "merged_legacy")
    (row,) = csv.DictReader((tmp_path / "merged_legacy" / "table.csv").open())
    assert row["algo"] == "gaifo" and row["seeds"] == "3"
    rows[0]["settings"] = "[not, json"
    with (legacy / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(AiloError, match="corrupt settings"):
        report([legacy], tmp_path / "rep_bad")
    assert not (tmp_path / "rep_bad").exists()


def test_reward_probe_scores_the_learner_and_reference_policies_with_a_runs_reward_nets(pipeline):
    d, tiny = pipeline
    ailo("train", "--algo", "ailo", "--task", "hopper", "--mismatch", "heavy", "--demos", d / "demos.h5",
         "--red", d / "red", "--out", d / "probe_run", "--steps", "256", "--eval-every", "0",
         "--final-eval-episodes", "1", *tiny, cwd=d)
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, str(ROOT / "bench" / "reward_probe.py")]
    p = subprocess.run([*cmd, d / "probe_run", "--policy", f"expert={d / 'expert' / 'policy'}", "--episodes", "2",
                        "--out", d / "probe.json"], cwd=d, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    rows = json.loads((d / "probe.json").read_text())["rows"]
    assert set(rows) == {"learner (mean action)", "learner (sampled)", "advisor (mean action)", "expert"}
    for r in rows.values():
        assert 1 <= r["length"] <= 1000 and r["episodes"] == 2
        assert np.isfinite(r["reward_per_step"]) and 0 <= r["red_per_step"] <= 1
    bad = subprocess.run([*cmd, d / "expert"], cwd=d, env=env, capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and bad.stderr.startswith("error:")


def test_tensorboard_events_hold_the_values_of_curve_csv(pipeline):
    from ailo.tblog import read_scalars

    d, tiny = pipeline
    run = d / "expert"
    rows = list(csv.DictReader((run / "curve.csv").open()))
    events = read_scalars(run / "events.out.tfevents.ailo")
    for key in rows[0]:
        series = [(int(r["env_steps"]), float(r[key])) for r in rows if r[key] not in ("", "nan")]
        if not series:
            continue
        got = events[key]
        assert [s for s, _ in got] == [s for s, _ in series], key
        np.testing.assert_allclose([v for _, v in got], [v for _, v in series], rtol=1e-6, atol=1e-30, err_msg=key)


def test_render_writes_a_gif_of_the_expected_frames_side_by_side_with_the_expert(pipeline, tmp_path):
    from PIL import Image

    d, tiny = pipeline
    out = json.loads(ailo("render", "--policy", d / "expert", "--mismatch", "heavy", "--expert", d / "expert",
                          "--out", tmp_path / "v.gif", "--max-steps", "12", "--frame-skip", "3", "--size", "64",
                          cwd=tmp_path).stdout)
    img = Image.open(tmp_path / "v.gif")
    assert img.size == (128, 64) and out["size"] == [128, 64]
    n = 0
    try:
        while True:
            img.seek(n)
            n += 1
    except EOFError:
        pass
    expected = -(-min(out["steps"], 12) // 3)
    assert n == out["frames"] == max(expected, -(-min(out["expert_steps"], 12) // 3))
    p = ailo("render", "--policy", d / "expert", "--out", tmp_path / "v.avi", cwd=tmp_path, ok=False)
    assert p.returncode == 2 and ".gif or .mp4" in p.stderr


def test_settings_lists_every_setting_of_ppo_and_of_an_algorithm_with_its_default(tmp_path):
    from dataclasses import fields

    from ailo.algorithms import get_algorithm
    from ailo.ppo import PPOConfig

    out = ailo("settings", "ppo", cwd=tmp_path).stdout
    keys = [line.split()[0] for line in out.splitlines() if line and not line.startswith(" ")]
    assert keys == [f.name.replace("_", "-") for f in fields(PPOConfig)]
    assert "entropy-bonus      reward" in out and "target-kl          none" in out and "lr-anneal          true" in out
    out = ailo("settings", "ailo", cwd=tmp_path).stdout
    assert [line.split()[0] for line in out.splitlines() if line and not line.startswith(" ")] == \
           [f.name.replace("_", "-") for f in fields(get_algorithm("ailo").Params)]
    assert "advisor-hidden" in out and "64,64" in out
    assert "no settings of its own" in ailo("settings", "rl", cwd=tmp_path).stdout
    p = ailo("settings", "nope", cwd=tmp_path, ok=False)
    assert p.returncode == 2 and p.stderr.strip().startswith("error: unknown settings 'nope'") and "Traceback" not in p.stderr


def test_paper_table_keeps_a_mismatch_at_another_factor_apart_and_without_the_papers_figure(tmp_path):
    """heavy:3 is not the paper's heavy (its x2): a row of its own beside heavy:2, with no paper value."""
    from ailo.stages.report import report

    runs = []
    for i, (mm, algo, v) in enumerate([("heavy:2", "ailo", 0.8), ("heavy:3", "ailo", 0.3), ("heavy:2", "gaifo", 0.5),
                                       ("heavy:3", "gaifo", 0.6)]):
        folder = _fake_run(tmp_path / f"r{i}", 0, [v], algo=algo)
        m = json.loads((folder / "metrics.json").read_text())
        (folder / "metrics.json").write_text(json.dumps({**m, "mismatch": mm}))
        runs.append(folder)
    report(runs, tmp_path / "rep")
    script = Path(__file__).resolve().parents[1] / "bench" / "paper_table.py"
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "rep" / "table.csv")], capture_output=True,
                         text=True, check=True).stdout
    rows = {tuple(c.strip() for c in line.split("|")[1:3]): line.split("|")[-2].strip()
            for line in out.splitlines() if line.startswith("| heavy")}
    assert rows == {("heavy", "ailo"): "0.67", ("heavy", "gaifo"): "0.44", ("heavy:3", "ailo"): "-",
                    ("heavy:3", "gaifo"): "-"}, out
    assert "hopper heavy: AILO 0.80" in out and "hopper heavy:3: AILO 0.30" in out
    # one seed a cell: no spread to rank by, and none printed as if it were 0
    assert "- hopper heavy: AILO 0.80 is not ranked (one seed: no spread) against the best baseline, gaifo 0.50 " \
           "(difference +0.30, spread none; seeds 1 and 1)" in out, out
