"""The reliability contract (docs/reliability.md), through the command line where a user meets it:
every bad input is one line naming the problem and the fix, exit code 2, no traceback, nothing
written and no user file touched; checkpoints resume exactly or refuse."""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import synthetic_hopper

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--n-envs", "2", "--n-steps", "64", "--minibatch", "64", "--epochs", "1", "--eval-every", "0",
        "--final-eval-episodes", "1", "--no-progress"]


def ailo(*args, cwd, ok=True, timeout=300):
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "ailo.cli.main", *map(str, args)], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=timeout)
    if ok:
        assert p.returncode == 0, p.stderr[-2000:]
    return p


def refused(p, *needles):
    assert p.returncode == 2, (p.returncode, p.stderr[-1500:])
    assert "Traceback" not in p.stderr and p.stderr.startswith("error: "), p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    for n in needles:
        assert n in p.stderr, (n, p.stderr)


def tree(folder: Path) -> dict:
    """Every file below ``folder`` with the hash of its content."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from ailo.demos import write_demos
    from ailo.red import save_red

    d = tmp_path_factory.mktemp("rel")
    demos, red = synthetic_hopper()
    write_demos(d / "demos.h5", demos.observations, demos.next_observations, task="hopper", mismatch="none",
                expert_return_mean=3000.0, expert_return_std=1.0, n_rollouts=1, seed=0)
    save_red(d / "red", red)
    return d


def _train(files, out, *extra, algo="ailo", ok=True, cwd=None):
    tiny = list(TINY)
    for flag in ("--n-envs", "--n-steps", "--minibatch", "--epochs", "--steps"):
        if flag in extra and flag in tiny:                  # the test's own value, given once
            i = tiny.index(flag)
            del tiny[i:i + 2]
    steps = [] if "--steps" in extra else ["--steps", "256"]
    return ailo("train", "--algo", algo, "--task", "hopper", "--mismatch", "heavy", "--demos", files / "demos.h5",
                "--red", files / "red", "--out", out, *steps, *tiny, *extra, cwd=cwd or out.parent, ok=ok)


# -- no user file is ever deleted, moved or overwritten --------------------------------------------

def test_pretrain_red_never_touches_a_user_folder_or_the_demos_file(files, tmp_path):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("precious")
    before = tree(user)
    refused(ailo("pretrain-red", "--demos", files / "demos.h5", "--out", user, "--epochs", "20", cwd=tmp_path, ok=False),
            "--force")
    assert tree(user) == before
    demo_hash = hashlib.sha256((files / "demos.h5").read_bytes()).hexdigest()
    refused(ailo("pretrain-red", "--demos", files / "demos.h5", "--out", files / "demos.h5", "--epochs", "20",
                 cwd=tmp_path, ok=False), "is a file")
    assert hashlib.sha256((files / "demos.h5").read_bytes()).hexdigest() == demo_hash
    assert not list(files.glob(".demos.h5*"))
    ailo("pretrain-red", "--demos", files / "demos.h5", "--out", user, "--epochs", "20", "--folds", "2",
         "--ensemble", "1", "--force", cwd=tmp_path)
    assert (user / "notes.txt").read_text() == "precious" and (user / "red.json").exists()


def test_training_refuses_another_runs_folder_and_force_replaces_only_its_files(files, tmp_path):
    out = tmp_path / "run"
    _train(files, out, algo="rl")
    assert (out / "best_policy").exists()
    (out / "my_notes.md").write_text("mine")
    refused(_train(files, out, ok=False), "holds a rl run", "--force")
    _train(files, out, "--force")
    assert not (out / "best_policy").exists() and (out / "advisor").exists()        # no stale rl artifacts
    assert (out / "my_notes.md").read_text() == "mine"
    refused(_train(files, tmp_path / "run" / "my_notes.md" / "x", ok=False, cwd=tmp_path), "under the file")
    refused(_train(files, out / "my_notes.md", ok=False, cwd=tmp_path), "is a file")


def test_output_files_of_other_kinds_are_refused(files, tmp_path):
    mine = tmp_path / "mine.h5"
    mine.write_text("not demonstrations")
    refused(ailo("collect-expert", "--expert", "scripted:grid", "--out", mine, cwd=tmp_path, ok=False), "--force")
    assert mine.read_text() == "not demonstrations"
    j = tmp_path / "mine.json"
    j.write_text("{}")
    refused(ailo("evaluate", "--policy", files / "red", "--out", j, cwd=tmp_path, ok=False), "not an ailo evaluation")
    assert j.read_text() == "{}"


# -- RED scores the same before and after save/load ------------------------------------------------

def test_pretrain_red_and_red_check_print_the_same_table_with_a_near_constant_column(tmp_path):
    from ailo.demos import write_demos

    demos, _ = synthetic_hopper()
    obs, nxt = demos.observations.copy(), demos.next_observations.copy()
    obs[:, 3] = 0.5 + 1e-4 * np.arange(len(obs))               # std far below the normalizer's 0.01 floor
    nxt[:, 3] = 0.5 + 1e-4 * np.arange(len(obs))
    write_demos(tmp_path / "d.h5", obs, nxt, task="hopper", mismatch="none", expert_return_mean=3000.0,
                expert_return_std=1.0, n_rollouts=1, seed=0)
    fit = json.loads(ailo("pretrain-red", "--demos", tmp_path / "d.h5", "--out", tmp_path / "red", "--epochs", "50",
                          "--folds", "2", "--ensemble", "1", cwd=tmp_path).stdout)
    chk = json.loads(ailo("red-check", "--red", tmp_path / "red", "--demos", tmp_path / "d.h5", cwd=tmp_path).stdout)
    assert fit["noise_table"] == chk["noise_table"]


# -- resume: exact, or refused ----------------------------------------------------------------------

def test_resume_refuses_any_change_that_shapes_the_run(files, tmp_path):
    out = tmp_path / "run"
    _train(files, out, "--steps", "384", "--checkpoint-every", "1")
    refused(_train(files, out, "--steps", "384", "--resume", "--param", "advisor-lr=0.01", ok=False),
            "advisor-lr=0.001", "advisor-lr=0.01")
    other = tmp_path / "other.h5"
    from ailo.demos import read_demos, write_demos

    d = read_demos(files / "demos.h5")
    write_demos(other, d.observations + 0.01, d.next_observations, task="hopper", mismatch="none",
                expert_return_mean=3000.0, expert_return_std=1.0, n_rollouts=1, seed=0)
    p = ailo("train", "--algo", "ailo", "--task", "hopper", "--mismatch", "heavy", "--demos", other, "--red",
             files / "red", "--out", out, "--steps", "384", *TINY, "--resume", cwd=tmp_path, ok=False)
    refused(p, "other demonstrations")
    refused(_train(files, out, "--steps", "128", "--resume", ok=False), "--steps may only grow")
    before = tree(out)
    refused(_train(files, out, "--steps", "384", "--resume", "--lr", "0.001", ok=False), "ppo.lr")
    assert tree(out) == before                                   # a refused resume changes nothing


def test_a_checkpoint_killed_between_its_two_files_resumes_the_previous_one(tmp_path):
    from ailo.checkpoint import load_state, save_state

    save_state(tmp_path, "trainer", {"x": np.arange(3.0), "n": 1}, kind="checkpoint", versioned=True)
    first = sorted(tmp_path.glob("trainer.*.safetensors"))
    # the next save wrote its tensors and was killed before its JSON: the old pair is still whole
    (tmp_path / "trainer.deadbeef0000.safetensors").write_bytes(b"partial")
    state = load_state(tmp_path, "trainer", kind="checkpoint")
    assert state["n"] == 1 and state["x"].tolist() == [0.0, 1.0, 2.0]
    save_state(tmp_path, "trainer", {"x": np.arange(4.0), "n": 2}, kind="checkpoint", versioned=True)
    assert len(list(tmp_path.glob("trainer.*.safetensors"))) == 1 and not first[0].exists()
    # tensors that do not match their JSON are refused, never loaded
    (next(tmp_path.glob("trainer.*.safetensors"))).write_bytes(first and b"x" * 64)
    from ailo.errors import AiloError

    with pytest.raises(AiloError, match="torn or corrupt"):
        load_state(tmp_path, "trainer", kind="checkpoint")


def test_kill_at_random_points_then_resume_is_exact_or_refused(files, tmp_path):
    """kill -9 a run at random moments (inside checkpoint writes too: one every iteration), resume
    each time; the finished run equals an uninterrupted one."""
    ref = tmp_path / "ref"
    t0 = time.time()
    _train(files, ref, "--steps", "1536", "--checkpoint-every", "1")
    duration = time.time() - t0
    out = tmp_path / "killed"
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "ailo.cli.main", "train", "--algo", "ailo", "--task", "hopper", "--mismatch",
           "heavy", "--demos", str(files / "demos.h5"), "--red", str(files / "red"), "--out", str(out), "--steps",
           "1536", *TINY, "--checkpoint-every", "1", "--resume"]
    rng = np.random.default_rng(0)
    kills = 0
    for _ in range(30):
        p = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        t_start, wait = time.time(), float(rng.uniform(0.35, 0.9)) * duration
        while p.poll() is None and time.time() - t_start < wait:
            time.sleep(0.02)
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            kills += 1
        p.wait()
        if p.returncode == 2:                                 # a refusal must say why, in one line
            refused(subprocess.CompletedProcess(cmd, 2, "", p.stderr.read()))
            pytest.fail("a resume after kill -9 was refused")
        if p.returncode == 0:
            if kills >= 3:
                break
            # it finished before it was killed 3 times: the machine runs faster now than when the
            # reference ran (other work beside the tests). Time the kills on a whole run of this
            # speed (kills == 0: it ran from the start) or kill sooner, and start over.
            duration = time.time() - t_start if kills == 0 else 0.8 * duration
            shutil.rmtree(out)
            kills = 0
    else:
        assert subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True).returncode == 0
    assert kills >= 3, kills
    a = [r for r in (ref / "curve.csv").read_text().splitlines()]
    b = [r for r in (out / "curve.csv").read_text().splitlines()]
    assert len(a) == len(b)
    cols = a[0].split(",")
    keep = [i for i, c in enumerate(cols) if not c.endswith("_time")]
    for ra, rb in zip(a[1:], b[1:]):
        assert [ra.split(",")[i] for i in keep] == [rb.split(",")[i] for i in keep]
    assert json.loads((out / "policy" / "policy.json").read_text()) == json.loads((ref / "policy" / "policy.json").read_text())
    assert (out / "policy" / "policy.safetensors").read_bytes() == (ref / "policy" / "policy.safetensors").read_bytes()


# -- one line, exit 2, nothing written ----------------------------------------------------------------

@pytest.mark.parametrize("extra, needle", [
    (["--minibatch", "1000"], "exceeds the rollout"),
    (["--n-envs", "0"], "'n-envs' is 0"),
    (["--n-steps", "0"], "'n-steps' is 0"),
    (["--ppo", "clip=0"], "'clip' is 0"),
    (["--ppo", "lr=-1"], "'lr' is -1"),
    (["--lr", "inf"], "finite"),
    (["--lr", "nan"], "finite"),
    (["--ppo", "gamma=nan"], "finite"),
    (["--param", "disc-lr=nan"], "finite"),
    (["--seed", "-1"], "'seed' is -1"),
    (["--steps", "0"], "'steps' is 0"),
    (["--param", "ailoo.advisor-lr=1"], "'ailoo' is not an algorithm"),
    (["--ppo", "no-such=1"], "unknown setting 'no-such' for MaxEnt PPO"),
    (["--param", "disc-hidden=128,abc"], "disc-hidden"),
    (["--param", "reward-form=wgan"], "use one of gail, airl, logd"),
    (["--ppo", "lr=1", "--lr", "2"], "given twice"),
    (["--param", "model-lr=0.01"], "setting model-lr=0.01 is not read without advisor-update=model"),
    (["--param", "model-lr=0.001"], "setting model-lr=0.001 is not read without advisor-update=model"),  # its default
])
def test_bad_settings_are_refused_before_anything_is_written(files, tmp_path, extra, needle):
    refused(_train(files, tmp_path / "run", *extra, ok=False), needle)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("mismatch, needle", [("heavy+heavy", "appears twice"), ("heavy:1e300", "outside"),
                                               ("none+heavy", "'none' cannot be composed")])
def test_nonsense_mismatches_are_refused(tmp_path, mismatch, needle):
    refused(ailo("describe", "--task", "hopper", "--mismatch", mismatch, cwd=tmp_path, ok=False), needle)


def test_bad_demonstrations_are_refused(files, tmp_path):
    from ailo.demos import write_demos
    import h5py

    same = np.ones((30, 11), np.float32)
    write_demos(tmp_path / "same.h5", same, same, task="hopper", mismatch="none", expert_return_mean=3000.0,
                expert_return_std=1.0, n_rollouts=1, seed=0)
    refused(ailo("pretrain-red", "--demos", tmp_path / "same.h5", "--out", tmp_path / "r", cwd=tmp_path, ok=False),
            "1 distinct transition", "at least 5")
    demos, _ = synthetic_hopper()
    write_demos(tmp_path / "one.h5", demos.observations[:1], demos.next_observations[:1], task="hopper",
                mismatch="none", expert_return_mean=3000.0, expert_return_std=1.0, n_rollouts=1, seed=0)
    refused(ailo("pretrain-red", "--demos", tmp_path / "one.h5", "--out", tmp_path / "r", cwd=tmp_path, ok=False),
            "at least 5")
    bad = tmp_path / "attr.h5"
    bad.write_bytes((files / "demos.h5").read_bytes())
    with h5py.File(bad, "a") as f:
        f.attrs["n_rollouts"] = "many"
    refused(ailo("pretrain-red", "--demos", bad, "--out", tmp_path / "r", cwd=tmp_path, ok=False), "'n_rollouts'")
    fifo = tmp_path / "fifo.h5"
    os.mkfifo(fifo)
    t = time.time()
    refused(ailo("pretrain-red", "--demos", fifo, "--out", tmp_path / "r", cwd=tmp_path, ok=False, timeout=60),
            "not a regular file")
    assert time.time() - t < 30 and not (tmp_path / "r").exists()


def test_a_red_of_another_task_or_width_is_refused(files, tmp_path):
    from ailo.demos import Demos, write_demos
    from ailo.red import REDConfig, pretrain_red, save_red

    rng = np.random.default_rng(0)
    s = rng.normal(size=(20, 11)).astype(np.float32)
    walker_like = Demos(s, s + 0.1, "walker", "Walker2d-v5", "none", 1.0, 0.0, 1, 0)
    save_red(tmp_path / "red_w", pretrain_red(walker_like, REDConfig(epochs=20, folds=2, ensemble=1)))
    p = ailo("train", "--algo", "ailo", "--task", "hopper", "--mismatch", "heavy", "--demos", files / "demos.h5",
             "--red", tmp_path / "red_w", "--out", tmp_path / "run", *TINY, cwd=tmp_path, ok=False)
    refused(p, "fit on walker")
    wide = rng.normal(size=(20, 17)).astype(np.float32)
    write_demos(tmp_path / "w.h5", wide, wide + 0.1, task="walker", mismatch="none", expert_return_mean=1.0,
                expert_return_std=0.0, n_rollouts=1, seed=0)
    refused(ailo("red-check", "--red", files / "red", "--demos", tmp_path / "w.h5", cwd=tmp_path, ok=False),
            f"RED {files / 'red'}")


def test_a_checkpoint_with_a_missing_key_is_refused(files, tmp_path):
    out = tmp_path / "run"
    _train(files, out)
    meta = json.loads((out / "checkpoint" / "trainer.json").read_text())
    del meta["state"]["counters"]
    (out / "checkpoint" / "trainer.json").write_text(json.dumps(meta))
    refused(_train(files, out, "--resume", "--steps", "512", ok=False), "checkpoint")


# -- divergence --------------------------------------------------------------------------------------

def test_divergence_stops_the_run_with_the_last_good_checkpoint(tmp_path):
    from ailo.algorithms import register
    from ailo.algorithms.rl import RL
    from ailo.errors import AiloError
    from ailo.trainer import TrainConfig
    from ailo.stages.common import run_training
    from conftest import tiny_config

    @register
    class Exploding(RL):
        name = "exploding-test"

        def reward(self, batch):
            r = np.array(batch.env_reward, dtype=np.float64)
            if self.ctx.ppo.iteration >= 2:
                r[0, 0] = np.nan
            return r

    cfg = tiny_config("exploding-test", iterations=5, checkpoint_every=1)
    assert isinstance(cfg, TrainConfig)
    with pytest.raises(AiloError, match=r"diverged at iteration 3 .*the reward is not finite"):
        run_training(cfg, tmp_path / "run", show_progress=False)
    info = json.loads((tmp_path / "run" / "diverged.json").read_text())
    assert info["iteration"] == 2
    ck = json.loads((tmp_path / "run" / "checkpoint" / "trainer.json").read_text())
    assert ck["state"]["counters"]["iteration"] == 2


# -- property-based: the parsers never raise anything but the one-line error -------------------------

def test_any_mismatch_string_parses_or_gives_the_one_line_error():
    hypothesis = pytest.importorskip("hypothesis")
    from hypothesis import given, settings, strategies as st

    from ailo.errors import AiloError
    from ailo.tasks import Mismatch, parse_mismatch

    alphabet = st.sampled_from(list("heavylightdragnone+:.-0123456789e ") + ["inf", "nan", "heavy", "drag", "light"])

    @settings(max_examples=400, deadline=None)
    @given(st.lists(alphabet, max_size=12).map("".join), st.sampled_from(["hopper", "grid", None]))
    def check(text, task):
        try:
            mm = parse_mismatch(text, task)
        except AiloError as e:
            assert "\n" not in str(e) and ":" in str(e)
        else:
            assert isinstance(mm, Mismatch)
            assert parse_mismatch(str(mm), task) == mm            # the canonical form parses back

    del hypothesis
    check()


def test_any_setting_override_builds_a_valid_config_or_gives_the_one_line_error():
    pytest.importorskip("hypothesis")
    from hypothesis import given, settings, strategies as st

    from ailo.algorithms.ailo import AILOParams
    from ailo.config import build, check
    from ailo.errors import AiloError
    from ailo.ppo import PPOConfig
    from ailo.red import REDConfig

    keys = st.sampled_from(["lr", "n-envs", "n_steps", "minibatch", "gamma", "hidden", "policy", "target-kl",
                            "advisor-lr", "is-clip", "reward-form", "epochs", "calibration", "target-scores", "bogus"])
    values = st.one_of(st.text(max_size=8), st.integers(-5, 10**6).map(str), st.floats(allow_nan=True).map(str),
                       st.sampled_from(["none", "true", "1e-3", "64,64", "tanh", "airl", "-0", "inf"]))

    @settings(max_examples=300, deadline=None)
    @given(st.sampled_from([PPOConfig, AILOParams, REDConfig]), st.dictionaries(keys, values, max_size=3))
    def check_build(cls, overrides):
        try:
            cfg = build(cls, overrides)
        except AiloError as e:
            assert "\n" not in str(e)
        else:
            check(cfg)

    check_build()


def test_a_checkpoint_older_than_a_setting_resumes_where_the_setting_has_its_before_value(tmp_path):
    """A checkpoint written by a version without ``advisor-contrast`` (or ``ppo.entropy-absorbing``)
    ran as their ``before`` values do: it resumes exactly there and is refused anywhere else."""
    from ailo.checkpoint import load_state, save_state
    from ailo.errors import AiloError
    from ailo.trainer import Trainer
    from conftest import same_rows, tiny_config

    demos, red = synthetic_hopper()

    def cfg(**params):
        c = tiny_config("ailo", mismatch="heavy", iterations=3)
        c.algo_params = {"advisor-contrast": 0.0, **params}        # the older versions' computation
        return c

    full = Trainer(cfg(), demos, red)
    full.run()
    t = Trainer(cfg(), demos, red)
    t.step()
    state = t.state_dict()
    for key in ("advisor-contrast", "ppo.entropy-absorbing"):    # as the older version wrote it
        del state["fingerprint"][key]
    save_state(tmp_path / "ck", "trainer", state, kind="checkpoint", versioned=True)
    old = load_state(tmp_path / "ck", "trainer", kind="checkpoint")
    resumed = Trainer(cfg(), demos, red)
    resumed.load_state_dict(old)
    resumed.run()
    same_rows(full.rows, resumed.rows)
    with pytest.raises(AiloError, match=r"advisor-contrast=0.0 \(by a version without the setting\), this run "
                                         r"asks advisor-contrast=0.5"):
        Trainer(cfg(**{"advisor-contrast": 0.5}), demos, red).load_state_dict(old)
    del old["fingerprint"]["advisor-lr"]                           # a setting without a value from before
    with pytest.raises(AiloError, match="by a version without the setting advisor-lr"):
        Trainer(cfg(), demos, red).load_state_dict(old)
    plain = tiny_config("ailo", mismatch="heavy", iterations=3)     # today's default, 0.5, is not the old one
    with pytest.raises(AiloError, match="advisor-contrast=0.0"):
        Trainer(plain, demos, red).load_state_dict(load_state(tmp_path / "ck", "trainer", kind="checkpoint"))
    t.close(), full.close(), resumed.close()


def test_load_run_reads_a_run_folder_written_before_a_setting_existed(tmp_path):
    """``stages.common.load_run`` (what the probes use) resumes a run whose config.json and
    checkpoint lack a setting added since, at the setting's ``before`` value."""
    import json

    from ailo.checkpoint import load_state, save_state
    from ailo.demos import write_demos
    from ailo.errors import AiloError
    from ailo.red import save_red
    from ailo.stages.common import load_run, run_training
    from conftest import tiny_config

    demos, red = synthetic_hopper()
    write_demos(tmp_path / "demos.h5", demos.observations, demos.next_observations, task="hopper", mismatch="none",
                expert_return_mean=3000.0, expert_return_std=1.0, n_rollouts=1, seed=0)
    save_red(tmp_path / "red", red)
    cfg = tiny_config("ailo", mismatch="heavy", iterations=2)
    cfg.algo_params = {"advisor-contrast": 0.0}
    run_training(cfg, tmp_path / "run", demos=demos, red=red, show_progress=False,
                 meta={"demos": str(tmp_path / "demos.h5"), "red": str(tmp_path / "red")})
    conf = json.loads((tmp_path / "run" / "config.json").read_text())
    del conf["algo_params"]["advisor_contrast"], conf["train"]["algo_params"]["advisor-contrast"]
    (tmp_path / "run" / "config.json").write_text(json.dumps(conf))          # as the older version wrote them
    ck = tmp_path / "run" / "checkpoint"
    state = load_state(ck, "trainer", kind="checkpoint")
    del state["fingerprint"]["advisor-contrast"]
    save_state(ck, "trainer", state, kind="checkpoint", versioned=True)
    t = load_run(tmp_path / "run")
    assert t.params.advisor_contrast == 0.0 and t.iteration == 2 and t.rows == state["rows"]
    t.close()
    shutil.rmtree(ck)                                                          # a folder without its checkpoint
    with pytest.raises(AiloError, match="holds no checkpoint: pass a finished run folder"):
        load_run(tmp_path / "run")


def test_a_run_folder_records_the_applied_entropy_target_and_one_from_before_a_default_changed_loads(tmp_path,
                                                                                                    monkeypatch):
    """config.json holds the target a run applied (the grid's 0.2 when it names none), so a later change
    of the default does not relabel it; a folder written when config.json held ``None`` (here at the grid's
    former 0.5 log 4 under `axis`) loads in ``load_run`` at the target its checkpoint was trained with."""
    import csv
    import json
    import math

    from ailo.checkpoint import load_state, save_state
    from ailo.demos import write_demos
    from ailo.stages.common import load_run, run_training
    from ailo.stages.report import report
    from ailo.trainer import Trainer
    from conftest import tiny_config
    from test_baselines import random_demos

    demos = random_demos("grid", n=5)
    write_demos(tmp_path / "demos.h5", demos.observations, demos.next_observations, task="grid", mismatch="none",
                expert_return_mean=1.0, expert_return_std=0.0, n_rollouts=1, seed=0)
    meta = {"demos": str(tmp_path / "demos.h5"), "red": None}
    run_training(tiny_config("gaifo", task="grid", mismatch="axis", iterations=2), tmp_path / "new", demos=demos,
                 show_progress=False, meta=meta)
    assert json.loads((tmp_path / "new" / "config.json").read_text())["train"]["ppo"]["entropy_target"] == 0.2
    former = 0.5 * math.log(4)
    run_training(tiny_config("gaifo", task="grid", mismatch="axis", iterations=2, ppo={"entropy_target": former}),
                 tmp_path / "old", demos=demos, show_progress=False, meta=meta)
    conf = json.loads((tmp_path / "old" / "config.json").read_text())
    conf["train"]["ppo"]["entropy_target"] = None                              # as the older version wrote it
    (tmp_path / "old" / "config.json").write_text(json.dumps(conf))
    reads = []
    for module in {sys.modules[load_run.__module__], sys.modules[Trainer.__module__]}:
        real = getattr(module, "load_state", None)
        if real is None:
            continue
        monkeypatch.setattr(module, "load_state", lambda *a, real=real, **k: reads.append(a[0]) or real(*a, **k))
    t = load_run(tmp_path / "old")
    assert t.ppo.entropy_target == former and t.iteration == 2
    assert reads == [tmp_path / "old" / "checkpoint"]                         # the checkpoint is read once
    t.close()
    # a report labels such a run with the target its checkpoint holds: it is apart from a run at 0.2, and a
    # run at 0.2 whose config.json says None groups with the new one
    run_training(tiny_config("gaifo", task="grid", mismatch="axis", iterations=2, seed=1), tmp_path / "same",
                 demos=demos, show_progress=False, meta=meta)
    conf = json.loads((tmp_path / "same" / "config.json").read_text())
    conf["train"]["ppo"]["entropy_target"] = None
    (tmp_path / "same" / "config.json").write_text(json.dumps(conf))
    report([tmp_path / "new", tmp_path / "old", tmp_path / "same"], tmp_path / "report")
    runs = list(csv.DictReader((tmp_path / "report" / "runs.csv").open()))
    targets = {Path(r["folder"]).name: json.loads(r["settings"])["ppo.entropy-target"] for r in runs}
    assert targets == {"new": "0.2", "same": "0.2", "old": json.dumps(former)}
    assert len({r["row"] for r in runs}) == 2
    ck = tmp_path / "old" / "checkpoint"                                       # and a fingerprint of before
    state = load_state(ck, "trainer", kind="checkpoint")
    state["fingerprint"]["ppo.entropy-target"] = None
    save_state(ck, "trainer", state, kind="checkpoint", versioned=True)
    t = load_run(tmp_path / "old")
    assert t.ppo.entropy_target == former and t.iteration == 2
    t.close()


#: The settings every checkpoint has recorded since checkpoints record settings. A setting added since
#: must say with ``before=`` what older runs ran with, or their folders can no longer be resumed or probed.
SETTINGS_OF_THE_FIRST_CHECKPOINTS = {
    "gaifo": {"absorbing", "disc_batch", "disc_hidden", "disc_lr", "disc_updates", "gp_coef", "lr_anneal",
              "reward_form"},
    "vail": {"absorbing", "beta_init", "beta_lr", "disc_batch", "disc_hidden", "disc_lr", "disc_updates", "gp_coef",
             "info_constraint", "latent_dim", "lr_anneal", "reward_form"},
    "i2l": {"absorbing", "buffer_capacity", "buffer_trajectories", "critic_batch", "critic_gp", "critic_hidden",
            "critic_lr", "critic_nonneg", "critic_updates", "disc_batch", "disc_hidden", "disc_lr", "disc_updates",
            "gp_coef", "lr_anneal", "reward_form"},
    "bco": {"bc_batch", "bc_lr", "bc_updates", "buffer_capacity", "inverse_batch", "inverse_hidden", "inverse_lr",
            "inverse_updates", "log_std_min"},
    "ailo": {"absorbing", "advisor_actions", "advisor_advantage", "advisor_entropy", "advisor_hidden",
             "advisor_log_std_min", "advisor_lr", "advisor_reward", "advisor_temperature", "advisor_update",
             "advisor_updates", "disc_batch", "disc_hidden", "disc_lr", "disc_updates", "gp_coef", "is_clip",
             "is_weights", "lr_anneal", "reward_form"},
    "ppo": {"alpha_lr", "alpha_min", "alpha_updates", "clip", "entropy_bonus", "entropy_target", "env_workers",
            "epochs", "gae_lambda", "gamma", "hidden", "init_alpha", "lr", "lr_anneal", "max_grad_norm", "minibatch",
            "n_envs", "n_steps", "normalize_obs", "normalize_reward", "policy", "target_kl", "vf_coef"},
}


def test_every_setting_added_since_the_first_checkpoints_says_what_older_runs_ran_with():
    from dataclasses import MISSING, fields

    from ailo.algorithms import algorithm_names, get_algorithm
    from ailo.ppo import PPOConfig
    from ailo.trainer import Trainer
    from conftest import tiny_config

    builtin = ("rl", "gaifo", "vail", "i2l", "bco", "ailo")       # other tests register plug-ins of their own
    assert set(builtin) <= set(algorithm_names())
    classes = {name: get_algorithm(name).Params for name in builtin} | {"ppo": PPOConfig}
    for name, cls in classes.items():
        without = {f.name for f in fields(cls) if f.metadata.get("before", MISSING) is MISSING}
        assert without <= SETTINGS_OF_THE_FIRST_CHECKPOINTS.get(name, set()), (name, without)
    # a checkpoint from before the model-* settings (one a tuple) resumes at their before values
    demos, red = synthetic_hopper()
    t = Trainer(tiny_config("ailo", mismatch="heavy", iterations=2), demos, red)
    t.step()
    state = t.state_dict()
    for key in ("model-hidden", "model-lr", "model-epochs"):
        del state["fingerprint"][key]
    resumed = Trainer(tiny_config("ailo", mismatch="heavy", iterations=2), demos, red)
    resumed.load_state_dict(state)
    assert resumed.iteration == 1
    t.close(), resumed.close()


def test_a_checkpoint_from_before_the_tasks_entropy_target_resumes_by_what_none_meant_then(tmp_path):
    """Fingerprints once held ``ppo.entropy-target`` as given (none: -|A|, Hopper's -3). Hopper's own
    target (-6) is applied when none is given: such a checkpoint resumes at -3 exactly and is refused,
    naming both numbers, at the new default; the grid's own target (0.2, since) likewise against its
    former 0.5 log 8."""
    import math

    from ailo.checkpoint import load_state, save_state
    from ailo.errors import AiloError
    from ailo.trainer import Trainer
    from conftest import same_rows, tiny_config

    before = {"hopper": -3.0, "grid": 0.5 * math.log(8)}                  # what "none" meant then

    def old_checkpoint(task: str, folder):
        t = Trainer(tiny_config("rl", task=task, iterations=3, ppo={"entropy_target": before[task]}))
        t.step()
        state = t.state_dict()
        state["fingerprint"]["ppo.entropy-target"] = None                # as the older version wrote it
        save_state(folder, "trainer", state, kind="checkpoint", versioned=True)
        t.close()
        return load_state(folder, "trainer", kind="checkpoint")

    old = old_checkpoint("hopper", tmp_path / "hopper")
    full = Trainer(tiny_config("rl", iterations=3, ppo={"entropy_target": -3.0}))
    full.run()
    resumed = Trainer(tiny_config("rl", iterations=3, ppo={"entropy_target": -3.0}))
    resumed.load_state_dict(old)
    resumed.run()
    same_rows(full.rows, resumed.rows)
    with pytest.raises(AiloError, match=r"written with ppo.entropy-target=-3.0, this run asks ppo.entropy-target=-6.0"):
        Trainer(tiny_config("rl", iterations=3)).load_state_dict(old)
    grid_old = old_checkpoint("grid", tmp_path / "grid")
    g = Trainer(tiny_config("rl", task="grid", iterations=3, ppo={"entropy_target": before["grid"]}))
    g.load_state_dict(grid_old)
    assert g.iteration == 1
    with pytest.raises(AiloError, match=r"written with ppo.entropy-target=1.03972.*this run asks ppo.entropy-target=0.2"):
        Trainer(tiny_config("rl", task="grid", iterations=3)).load_state_dict(grid_old)
    full.close(), resumed.close(), g.close()
