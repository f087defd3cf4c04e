"""docs/extending.md's worked example is real code: it registers, trains, checkpoints and resumes."""

import re
from pathlib import Path

import numpy as np

from conftest import same_rows, synthetic_hopper, tiny_config

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"


def test_the_worked_example_trains_and_resumes_exactly(tmp_path):
    code = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)[0]
    assert len(code.strip().splitlines()) < 60
    namespace: dict = {"__name__": "state_gail_example"}
    exec(compile(code, str(DOC), "exec"), namespace)

    from ailo.algorithms import algorithm_names, get_algorithm
    from ailo.trainer import Trainer

    assert "state-gail" in algorithm_names() and get_algorithm("state-gail") is namespace["StateGAIL"]
    demos, _ = synthetic_hopper()
    cfg = lambda: tiny_config("state-gail", mismatch="heavy", iterations=3, algo_params={"lr-anneal": True})  # noqa: E731
    a = Trainer(cfg(), demos=demos)
    a.run()
    assert {"disc_loss", "disc_acc_expert", "disc_acc_learner"} <= set(a.rows[-1])
    assert a.algo.optimizers()[0][0].param_groups[0]["lr"] < 1e-4           # annealed
    b = Trainer(cfg(), demos=demos)
    b.step()
    b.save_checkpoint(tmp_path / "ck")
    c = Trainer(cfg(), demos=demos)
    c.resume(tmp_path / "ck")
    c.run()
    same_rows(a.rows, c.rows)
    assert np.isfinite(a.rows[-1]["disc_loss"])


def test_registering_before_the_first_lookup_keeps_the_built_in_algorithms():
    """A plugin registered in a fresh process, before anything looked the registry up, is added to
    the built-in algorithms (it once replaced them all)."""
    import subprocess
    import sys

    code = ("from ailo.algorithms import algorithm_names, get_algorithm, register\n"
            "from ailo.algorithms.rl import RL\n"
            "@register\n"
            "class Mine(RL):\n    name = 'mine'\n"
            "assert get_algorithm('mine') is Mine and get_algorithm('ailo').name == 'ailo'\n"
            "print(','.join(algorithm_names()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-400:]
    assert out.stdout.split()[-1] == "gaifo,vail,i2l,bco,ailo,rl,mine"
