"""bench/benchmark.py's job list: the settings each run gets."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import benchmark  # noqa: E402


def _jobs(*argv):
    ap = benchmark.parser()
    return benchmark.make_jobs(ap.parse_args(["--demos", "d.h5", "--red", "r", *argv]), ap)


def test_benchmark_jobs_share_ppo_settings_and_take_scoped_overrides():
    jobs = _jobs("--algos", "ailo", "rl", "--mismatches", "heavy", "drag", "--seeds", "0", "1",
                 "--ppo", "lr=3e-4", "--ppo", "rl.epochs=2", "--param", "ailo.advisor-lr=0.01")
    assert len(jobs) == 8 and {j["ppo"]["lr"] for j in jobs} == {3e-4}
    by = {(j["algo"], j["mismatch"], j["seed"]): j for j in jobs}
    assert by["rl", "drag", 1]["ppo"]["epochs"] == 2 and by["ailo", "drag", 1]["ppo"]["epochs"] == benchmark.PPO["epochs"]
    assert by["rl", "heavy", 0]["ppo"]["normalize_reward"] is True        # the oracle's reward scaling
    assert "normalize_reward" not in by["ailo", "heavy", 0]["ppo"]
    assert by["ailo", "heavy", 0]["params"]["advisor-lr"] == 0.01 and by["rl", "heavy", 0]["params"] == {}
    assert by["ailo", "heavy", 1]["out"].endswith("ailo-heavy-s1")


@pytest.mark.parametrize("bad", [["--ppo", "lr"], ["--ppo", "vail.lr=1"], ["--param", "advisor-lr=1"]])
def test_benchmark_rejects_malformed_overrides(bad):
    with pytest.raises(SystemExit) as e:
        _jobs("--algos", "ailo", *bad)
    assert e.value.code == 2
