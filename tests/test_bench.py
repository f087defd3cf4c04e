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
    assert by["rl", "drag", 1]["ppo"]["epochs"] == 2 and "epochs" not in by["ailo", "drag", 1]["ppo"]  # the default
    assert by["ailo", "heavy", 0]["params"]["advisor-lr"] == 0.01 and by["rl", "heavy", 0]["params"] == {}
    assert by["ailo", "heavy", 1]["out"].endswith("ailo-heavy-s1")


def test_benchmark_overrides_take_the_types_of_the_fields_they_set():
    job = _jobs("--algos", "ailo", "--ppo", "epochs=10", "--ppo", "lr-anneal=yes", "--ppo", "target-kl=none",
                "--param", "ailo.advisor-update=pg", "--param", "ailo.advisor-advantage=none",
                "--param", "ailo.is-clip=5")[0]
    assert job["ppo"]["epochs"] == 10 and isinstance(job["ppo"]["epochs"], int)
    assert job["ppo"]["lr_anneal"] is True and job["ppo"]["target_kl"] is None
    assert job["params"]["advisor-advantage"] == "none" and job["params"]["is-clip"] == 5.0


@pytest.mark.parametrize("bad", [["--ppo", "lr"], ["--ppo", "vail.lr=1"], ["--param", "advisor-lr=1"],
                                 ["--ppo", "lr=fast"], ["--ppo", "no-such-key=1"], ["--param", "ailo.no-such=1"],
                                 ["--param", "ailo.is-clip=maybe"], ["--param", "ailo.advisor-advantage=none"],
                                 ["--param", "ailo.advisor-advantage=centered"]])    # named at its default, unread by awr
def test_benchmark_rejects_malformed_overrides(bad):
    with pytest.raises(SystemExit) as e:
        _jobs("--algos", "ailo", *bad)
    assert e.value.code == 2


def test_a_run_locked_by_another_benchmark_process_is_skipped_and_a_finished_one_is_read(tmp_path):
    import fcntl
    import json

    job = _jobs("--algos", "rl", "--mismatches", "heavy", "--runs", str(tmp_path))[0]
    out = Path(job["out"])
    out.mkdir(parents=True)
    (out / "metrics.json").write_text(json.dumps({"final_eval_normalized": 0.5}))
    with open(out.parent / f".{out.name}.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert "skipped" in benchmark.run_one(job)                  # nothing trained, nothing written
    assert benchmark.run_one(job) == {"final_eval_normalized": 0.5}  # the lock went with its holder


def test_grid_makes_expert_demos_red_runs_and_report_then_a_second_call_redoes_nothing(tmp_path, monkeypatch):
    import csv

    import grid

    monkeypatch.setitem(grid.EXPERTS, "hopper", {**grid.EXPERTS["hopper"], "steps": 2048})               # one iteration: a poor but real expert
    monkeypatch.setattr(grid, "RED", {"epochs": 100, "ensemble": 2})
    argv = ["hopper", "--algos", "gaifo", "--mismatches", "heavy", "--seeds", "0", "--steps", "1024",
            "--runs", str(tmp_path / "runs"), "--report", str(tmp_path / "report"), "--workers", "1"]
    grid.main(argv)
    made = [tmp_path / "runs" / "experts" / "hopper" / p for p in ("expert/metrics.json", "demos.h5", "red/summary.json")]
    run = tmp_path / "runs" / "hopper" / "gaifo-heavy-s0" / "metrics.json"
    made.append(run)
    assert all(p.exists() for p in made)
    rows = list(csv.DictReader(open(tmp_path / "report" / "table.csv")))
    assert [(r["algo"], r["mismatch"]) for r in rows] == [("gaifo", "heavy:2")]
    stamps = [p.stat().st_mtime_ns for p in made]
    grid.main(argv)                                                      # everything exists: nothing is redone
    assert [p.stat().st_mtime_ns for p in made] == stamps


def test_grid_refuses_rows_outside_the_grid():
    import grid

    with pytest.raises(SystemExit) as e:
        grid.main(["ant", "--mismatches", "heavy"])
    assert e.value.code == 2


def test_ablation_puts_each_run_on_its_sweep_with_ratio_one_on_both(tmp_path):
    import csv

    import ablation_plot

    task, (a, b), seeds = ablation_plot.ABLATION["task"], ablation_plot.ABLATION["algos"][:2], ablation_plot.ABLATION["seeds"]
    fields = ["task", "mismatch", "algo", "seed", *ablation_plot.FIELDS]
    rows = [(task, "none", a, seeds[0], 0.8), (task, "none", a, seeds[1], 0.6), (task, "heavy:1.5", a, seeds[0], 0.5),
            (task, "heavy:1.5", a, seeds[1], 0.3), (task, "drag:3", b, seeds[0], 0.2),
            (task, "drag:3", b, seeds[0], 0.2),                   # the same run in two reports counts once
            (task, "heavy:2+drag:2", a, seeds[0], 0.9),           # a composition is on neither sweep
            ("hopper", "heavy:1.5", a, seeds[0], 0.9), (task, "heavy:1.5", "bco", seeds[0], 0.9),
            (task, "heavy:1.5", a, 99, 0.9)]                     # another task, algorithm or seed: left out
    path = tmp_path / "runs.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(fields)
        for t, m, al, s, v in rows:
            w.writerow([t, m, al, s, v, v, v * 5000, v * 4000])
    ablation_plot.main([str(path), "--out", str(tmp_path / "out")])
    got = {(r["sweep"], float(r["ratio"]), r["algo"]): r for r in csv.DictReader(open(tmp_path / "out" / "ablation.csv"))}
    assert set(got) == {("heavy", 1.0, a), ("drag", 1.0, a), ("heavy", 1.5, a), ("drag", 3.0, b)}
    assert float(got["heavy", 1.0, a]["final_normalized_mean"]) == pytest.approx(0.7)
    assert float(got["drag", 1.0, a]["final_normalized_std"]) == pytest.approx(0.1414214, rel=1e-5)   # ddof 1
    assert float(got["heavy", 1.5, a]["final_return_mean"]) == pytest.approx(2000)
    assert got["drag", 3.0, b]["seeds"] == str(seeds[0]) and got["drag", 3.0, b]["final_normalized_std"] == "nan"
    assert (tmp_path / "out" / "ablation.png").stat().st_size > 0
    assert "| 1.5 | " + a in (tmp_path / "out" / "ablation.md").read_text()


def test_compute_table_sums_each_reports_runs_by_the_task_and_algorithm_runs_csv_names(tmp_path, capsys):
    import csv

    import compute_table
    from ailo.stages.report import curve_file

    def report(grid, runs):
        folder = tmp_path / grid
        (folder / "curves").mkdir(parents=True)
        with (folder / "runs.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, ["row", "algo", "task", "mismatch", "seed"])
            w.writeheader()
            for row, algo, task, mm, seed, steps, secs in runs:
                run = {"row": row, "algo": algo, "task": task, "mismatch": mm, "seed": seed}
                w.writerow(run)
                (folder / "curves" / curve_file(run)).write_text(
                    f"env_steps,wall_time\n1000,1.0\n{steps},{secs}\n")

    # a row label that is not the algorithm (an ablation variant) still counts under its algorithm
    report("g1", [("ailo", "ailo", "hopper", "heavy:2", 0, 1_000_000, 360.0),
                  ("ailo (frozen advisor)", "ailo", "hopper", "heavy:2", 0, 1_000_000, 480.0),
                  ("gaifo", "gaifo", "walker", "drag:2", 1, 500_000, 300.0)])
    # a sub-report: one run of its own, one the pooled g1 holds too (the same curve, counted once)
    report("g1/extra", [("ailo", "ailo", "hopper", "heavy:2", 0, 1_000_000, 360.0),
                        ("ailo", "ailo", "hopper", "heavy:2", 7, 1_000_000, 600.0)])
    # another grid beside earlier runs it copied, and replaced code's runs: neither counted again
    report("g2", [("ailo", "ailo", "hopper", "heavy:2", 0, 1_000_000, 360.0)])
    report("superseded/g0", [("ailo", "ailo", "hopper", "heavy:2", 3, 1_000_000, 900.0)])
    compute_table.main(tmp_path)
    out = capsys.readouterr().out
    assert "| g1 | hopper | ailo | 3 | 3,000,000 | 0.40 h | 8.0 |" in out     # median of 6, 8 and 10 min per 1M
    assert "| g1 | walker | gaifo | 1 | 500,000 | 0.08 h | 10.0 |" in out
    assert "| g1 | 4 | 3,500,000 | 0.48 h |" in out
    assert "| g2 " not in out and "superseded" not in out and "g0" not in out


def test_grid_links_the_ablation_points_another_grid_already_ran_instead_of_running_them_again(tmp_path):
    import json

    import grid

    runs = tmp_path / "runs"
    demos = runs / "experts" / "walker" / "demos.h5"

    def done(mm, algo, seed, steps=1_000_000, demos=demos, red=runs / "experts" / "walker" / "red"):
        d = benchmark.run_folder(runs / "walker", algo, mm, seed)
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"train": {"steps": steps}, "demos": str(demos),
                                                    "red": str(red)}))
        (d / "metrics.json").write_text("{}")
        return d

    heavy = done("heavy", "ailo", 0)
    done("drag", "gaifo", 1, steps=500_000)                  # another budget: not the same run
    done("drag", "ailo", 1, demos=tmp_path / "other.h5")     # other demonstrations: not the same run
    done("drag", "ailo", 0, red=tmp_path / "other_red")      # another RED: not the same run
    done("light", "ailo", 0)                                 # light:0.5 is on no ablation sweep
    made = grid.reuse_same_runs("ablation_walker", runs, 1_000_000)
    assert made == [benchmark.run_folder(runs / "ablation_walker", "ailo", "heavy:2", 0)]
    assert made[0].resolve() == heavy.resolve() and (made[0] / "metrics.json").exists()
    assert grid.reuse_same_runs("ablation_walker", runs, 1_000_000) == []      # already linked
    assert sorted(p.name for p in (runs / "ablation_walker").iterdir()) == ["ailo-heavy:2-s0"]


def test_stability_counts_late_falls_below_the_best_so_far_and_averages_late_training_episodes(tmp_path):
    import stability

    curve = tmp_path / "c.csv"
    rows = [(100, 0.2, 0.1), (200, 0.9, 0.5), (300, 0.8, float("nan")), (400, 0.5, 0.3), (500, 0.95, 0.7)]
    curve.write_text("env_steps,eval_normalized,train_normalized\n" + "".join(f"{s},{e},{t}\n" for s, e, t in rows)
                     + "550,,0.9\n")                            # an iteration without an evaluation: not counted
    got = stability.run_stats(curve, after=250, margin=0.2)
    assert got["peak"] == 0.95 and got["final"] == 0.95 and got["drop"] == 0
    assert got["late_below"] == pytest.approx(1 / 3)            # 0.5 is 0.4 below 0.9; 0.8 is not
    assert got["late_eval"] == pytest.approx((0.8 + 0.5 + 0.95) / 3)
    assert got["late_train"] == pytest.approx((0.3 + 0.7) / 2)  # the nan (no episode ended) left out


def test_signals_plot_draws_the_chosen_columns_of_a_report_and_refuses_a_column_the_curves_lack(tmp_path, capsys):
    import csv

    import signals_plot
    from ailo.stages.report import curve_file, curve_series

    folder = tmp_path / "rep"
    (folder / "curves").mkdir(parents=True)
    run = {"row": "gaifo", "algo": "gaifo", "task": "humanoid", "mismatch": "drag:2", "seed": 0}
    other = dict(run, row="ailo", algo="ailo")       # its curve has a column gaifo's lacks
    with (folder / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(run))
        w.writeheader()
        w.writerows([run, other])
    (folder / "curves" / curve_file(run)).write_text(
        "env_steps,alpha,eval_normalized\n100,0.0001,\n200,0.5,0.1\n300,nan,0.2\n")
    (folder / "curves" / curve_file(other)).write_text("env_steps,alpha,eval_normalized,advisor_action_gap\n100,1,0.1,0.3\n")
    rows = list(csv.DictReader((folder / "curves" / curve_file(run)).open()))
    assert [list(a) for a in curve_series(rows, "eval_normalized")] == [[200.0, 300.0], [0.1, 0.2]]
    assert [list(a) for a in curve_series(rows, "alpha")] == [[100.0, 200.0], [0.0001, 0.5]]
    out = tmp_path / "fig.png"
    signals_plot.main([str(folder), "--columns", "eval_normalized", "alpha", "--log", "alpha", "--out", str(out)])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    signals_plot.main([str(folder), "--columns", "advisor_action_gap", "--out", str(tmp_path / "adv.png")])
    assert (tmp_path / "adv.png").is_file()
    capsys.readouterr()
    signals_plot.main([str(folder), "--columns", "alpha", "advisor_action_gap", "--out", str(out), "--table"])
    table = capsys.readouterr().out
    # gaifo's alpha: its last set value is 0.5 (the nan row is skipped); it logs no advisor_action_gap
    assert "| gaifo | drag:2 | 0.5 ± - (n=1) | - |" in table
    assert "| ailo | drag:2 | 1 ± - (n=1) | 0.3 ± - (n=1) |" in table
    seed2 = dict(run, seed=1)
    with (folder / "runs.csv").open("a", newline="") as fh:
        csv.DictWriter(fh, list(run)).writerow(seed2)
    (folder / "curves" / curve_file(seed2)).write_text("env_steps,alpha,eval_normalized\n100,0.7,0.3\n")
    signals_plot.main([str(folder), "--columns", "alpha", "--out", str(out), "--table"])
    assert "| gaifo | drag:2 | 0.6 ± 0.14 (n=2) |" in capsys.readouterr().out    # mean of 0.5 and 0.7, ddof 1
    signals_plot.main([str(folder), "--columns", "advisor_action_gap", "--out", str(out), "--table"])
    assert "gaifo" not in capsys.readouterr().out.split("columns)")[1]        # no advisor column: no gaifo row
    for bad in (["--columns", "nope"], ["--columns", "alpha", "--mismatch", "light:0.5"],
                ["--columns", "alpha", "--log", "eval_normalized"]):
        with pytest.raises(SystemExit) as e:
            signals_plot.main([str(folder), *bad, "--out", str(tmp_path / "other.png")])
        assert e.value.code == 2
    (folder / "curves" / curve_file(other)).write_bytes(b"env_steps,alpha\n\xff,1\n")      # undecodable bytes
    with pytest.raises(SystemExit) as e:
        signals_plot.main([str(folder), "--columns", "alpha", "--out", str(tmp_path / "other.png")])
    assert e.value.code == 2
    assert not (tmp_path / "other.png").exists()


def test_paired_sets_each_seed_beside_its_twin_and_refuses_a_setting_or_base_the_labels_lack(tmp_path, capsys):
    import csv

    import paired

    folder = tmp_path / "rep"
    folder.mkdir()
    cols = ["row", "algo", "mismatch", "seed", "final_normalized", "last5_normalized"]
    rows = [["ailo (x=\"a\")", "ailo", "heavy:2", 100, 0.5, 0.4], ["ailo (x=\"b\")", "ailo", "heavy:2", 100, 0.8, 0.6],
            ["ailo (x=\"a\")", "ailo", "heavy:2", 101, 0.7, 0.7], ["ailo (x=\"b\")", "ailo", "heavy:2", 101, 0.6, 0.8],
            ["ailo (x=\"b\")", "ailo", "heavy:2", 102, 0.9, 0.9],          # no twin: left out of the differences
            ["gaifo (x=\"a\")", "gaifo", "heavy:2", 100, 0.2, 0.2], ["gaifo (x=\"b\")", "gaifo", "heavy:2", 100, 0.3, 0.3]]

    def write(rows):
        with (folder / "runs.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            w.writerows(rows)

    write(rows)
    paired.main([str(folder), "--setting", "x", "--base", "a"])
    out = capsys.readouterr().out
    ailo = next(line for line in out.splitlines() if line.startswith("| ailo | heavy:2"))
    assert "100: 0.50 / 0.40 -> 0.80 / 0.60; 101: 0.70 / 0.70 -> 0.60 / 0.80" in ailo
    assert "+0.10 ± 0.28 (n=2)" in ailo and "1 of 2" in ailo             # +0.3 and -0.1; sample std 0.283
    assert "| **all** | b | +0.10 ± 0.20 (n=3) | +0.13 ± 0.06 (n=3) | 2 of 3 |" in out   # last 5: +0.2, +0.1, +0.1
    assert "ailo heavy:2 seed 102 (b only)" in out
    for bad in (["--setting", "y", "--base", "a"], ["--setting", "x", "--base", "c"],
                ["--setting", "x", "--base", "a", "--ignore", "x"]):
        with pytest.raises(SystemExit) as e:
            paired.main([str(folder), *bad])
        assert e.value.code == 2
    # a second setting splits the pairs; --ignore pairs across it again
    write([["ailo (x=\"a\", t=1.0)", "ailo", "heavy:2", 0, 0.5, 0.5],
           ["ailo (x=\"b\", t=3.0)", "ailo", "heavy:2", 0, 0.9, 0.8]])
    with pytest.raises(SystemExit) as e:
        paired.main([str(folder), "--setting", "x", "--base", "a"])
    assert e.value.code == 2
    capsys.readouterr()
    paired.main([str(folder), "--setting", "x", "--base", "a", "--ignore", "t"])
    out = capsys.readouterr().out
    assert "Paired across t" in out and "| **all** | b | +0.40 (n=1) | +0.30 (n=1) | 1 of 1 |" in out


def test_alpha_episodes_finds_the_rise_and_the_shortest_episodes_after_it_and_flags_a_collapse(tmp_path, capsys):
    import csv

    import alpha_episodes
    from ailo.stages.report import curve_file

    # alpha passes 1e-3 at 300 steps; 120-step episodes before, 40 after: a collapse
    rows = [{"env_steps": "100", "alpha": "0.0001", "train_length": "90", "eval_normalized": "0.1"},
            {"env_steps": "200", "alpha": "0.0005", "train_length": "120", "eval_normalized": ""},
            {"env_steps": "300", "alpha": "0.004", "train_length": "110", "eval_normalized": "0.2"},
            {"env_steps": "400", "alpha": "0.2", "train_length": "40", "eval_normalized": "0.05"},
            {"env_steps": "500", "alpha": "0.01", "train_length": "nan", "eval_normalized": "0.07"}]
    got = alpha_episodes.summarize(rows, 1e-3, 100)
    assert got == {"alpha_passed_at": 300, "longest_before": 120.0, "shortest_after": 40.0, "alpha_peak": 0.2,
                   "final_normalized": 0.07, "collapsed": True}
    assert alpha_episodes.summarize(rows, 1e-3, 30)["collapsed"] is False
    assert alpha_episodes.summarize(rows, 1.0, 100) is None               # alpha never passed 1.0

    folder = tmp_path / "rep"
    (folder / "curves").mkdir(parents=True)
    run = {"row": "gaifo", "algo": "gaifo", "task": "humanoid", "mismatch": "drag:2", "seed": 3, "folder": "x"}
    with (folder / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(run))
        w.writeheader()
        w.writerow(run)
    with (folder / "curves" / curve_file(run)).open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    alpha_episodes.main([str(folder)])
    assert "| rep | gaifo drag:2 | 3 | 300 | 120 | 40 | 0.2 | 0.070 | yes |" in capsys.readouterr().out
    capsys.readouterr()
    (folder / "curves" / curve_file(run)).write_bytes(b"env_steps,alpha\n\xff\xfe,1\n")     # undecodable bytes
    with pytest.raises(SystemExit) as e:
        alpha_episodes.main([str(folder)])
    assert e.value.code == 2 and "corrupt" in capsys.readouterr().err
    (folder / "curves" / curve_file(run)).unlink()
    for bad in ([str(folder)], [str(tmp_path / "none")]):
        with pytest.raises(SystemExit) as e:
            alpha_episodes.main(bad)
        assert e.value.code == 2


def test_advice_probe_reads_no_action_effect_from_a_reward_net_blind_to_the_action(tmp_path):
    import advice_probe
    import torch

    from ailo.trainer import Trainer
    from conftest import synthetic_hopper, tiny_config

    demos, red = synthetic_hopper()
    t = Trainer(tiny_config("ailo", mismatch="heavy", iterations=1), demos, red)
    t.run()
    m = advice_probe.probe(t)
    assert m["state_std"] > 0 and m["action_std"] > 0 and m["action_gap"] >= 0
    with torch.no_grad():                      # cut f_omega's action inputs: it scores states alone
        first = t.algo.f.body[0]
        first.weight[:, t.algo.obs_dim:] = 0.0
    blind = advice_probe.probe(t)
    t.close()
    assert blind["action_std"] < 1e-6 and abs(blind["advice"]) < 1e-6
    assert blind["state_std"] > 0
    (tmp_path / "run").mkdir()
    with pytest.raises(SystemExit) as e:
        advice_probe.main([str(tmp_path / "run")])
    assert e.value.code == 2


def test_report_subset_keeps_the_chosen_algorithms_rows_and_curves_and_refuses_bad_input(tmp_path, capsys):
    import csv

    import report_subset
    from ailo.stages.report import curve_file, read_report_csv

    folder = tmp_path / "rep"
    (folder / "curves").mkdir(parents=True)
    runs = [{"row": a, "algo": a, "task": "hopper", "mismatch": "heavy:2", "seed": s, "folder": f"x/{a}{s}"}
            for a in ("ailo", "gaifo") for s in (0, 1)]
    with (folder / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(runs[0]))
        w.writeheader()
        w.writerows(runs)
    for r in runs:
        (folder / "curves" / curve_file(r)).write_text(f"env_steps,eval_normalized\n100,{r['seed']}\n")
    report_subset.main([str(folder), "--algos", "gaifo", "--out", str(tmp_path / "sub")])
    kept = read_report_csv(tmp_path / "sub" / "runs.csv")
    assert [(r["algo"], r["seed"]) for r in kept] == [("gaifo", "0"), ("gaifo", "1")]
    assert sorted(p.name for p in (tmp_path / "sub" / "curves").iterdir()) == sorted(
        curve_file(r) for r in runs if r["algo"] == "gaifo")
    for bad in (["--algos", "vail", "--out", str(tmp_path / "new")],        # not in the report
                ["--algos", "gaifo", "--out", str(tmp_path / "sub")]):      # out exists
        with pytest.raises(SystemExit) as e:
            report_subset.main([str(folder), *bad])
        assert e.value.code == 2
    assert not (tmp_path / "new").exists()


def test_bench_tables_refuse_a_corrupt_report_csv_with_one_line(tmp_path, capsys):
    """Every script that reads committed reports exits 2 with one line on undecodable bytes."""
    import subprocess

    import ablation_plot
    import paired
    import stability

    rep = tmp_path / "grid"
    (rep / "curves").mkdir(parents=True)
    (rep / "runs.csv").write_bytes(b"row,algo\n\xff\xfe,1\n")
    (rep / "table.csv").write_bytes(b"task,algo\n\xff\xfe,1\n")
    calls = [(stability.main, [str(tmp_path), "--grids", "grid"]),
             (paired.main, [str(rep), "--setting", "advisor-lr", "--base", "0.001"]),
             (ablation_plot.main, [str(rep / "runs.csv"), "--out", str(tmp_path / "out")])]
    for main, argv in calls:
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2 and "corrupt" in capsys.readouterr().err, main
    assert not (tmp_path / "out").exists()
    bench = Path(__file__).resolve().parents[1] / "bench"
    for script, arg in (("paper_table.py", rep / "table.csv"), ("compute_table.py", tmp_path)):
        out = subprocess.run([sys.executable, str(bench / script), str(arg)], capture_output=True, text=True)
        assert out.returncode == 2 and "corrupt" in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_eq4_probe_finds_actions_at_least_as_good_as_every_policys_and_refuses_bad_input(tmp_path, capsys,
                                                                                          monkeypatch):
    import advice_probe
    import eq4_probe
    import numpy as np

    from ailo.policy_io import load_policy, save_policy
    from ailo.trainer import Trainer
    from conftest import synthetic_hopper, tiny_config

    demos, red = synthetic_hopper()
    t = Trainer(tiny_config("ailo", mismatch="heavy", iterations=1), demos, red)
    t.run()
    save_policy(tmp_path / "expert", t.algo.advisor, t.algo.norm, {})
    score, dist = eq4_probe.probe(t, load_policy(tmp_path / "expert"))
    t.close()
    assert all(0.0 <= v <= 1.0 for v in score.values()), score
    assert score["best"] >= max(score[k] for k in ("learner", "advisor", "zero", "uniform", "expert")), score
    assert score["expert"] == pytest.approx(score["advisor"]) and dist["advisor"] == pytest.approx(0.0, abs=1e-9)
    assert dist["learner"] > 0
    # the search itself: a separable score peaked inside the box
    peak = np.array([0.3, -0.5])
    found = eq4_probe.cem(lambda a: -((a - peak) ** 2).sum(1), 4, -np.ones(2), np.ones(2), np.random.default_rng(0))
    assert np.abs(found - peak).max() < 0.05
    (tmp_path / "run").mkdir()
    for bad in ([str(tmp_path / "run")], [str(tmp_path / "run"), "--expert", str(tmp_path / "none")]):
        with pytest.raises(SystemExit) as e:
            eq4_probe.main(bad)
        assert e.value.code == 2
    capsys.readouterr()
    t = Trainer(tiny_config("ailo", mismatch="heavy", iterations=1), demos, red)
    monkeypatch.setattr(advice_probe, "load", lambda run: t)
    eq4_probe.main([str(tmp_path / "run"), "--expert", str(tmp_path / "expert")])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith(f"| {tmp_path.name}/run |")]
    assert len(rows) == 2 and len(rows[0].split("|")) == 9 and len(rows[1].split("|")) == 7, rows


def test_advisor_lag_finds_the_exit_and_averages_the_advisor_signals_before_it(tmp_path, capsys):
    import csv

    import advisor_lag
    from ailo.stages.report import curve_file

    # the learner passes 0.6 at 300 steps; before it the advisor is ahead (by > 0.1) once out of two
    rows = [{"env_steps": "100", "eval_normalized": "0.2", "advisor_normalized": "0.4", "is_ess": "0.4",
             "advisor_action_gap": "1.0", "red_learner": "0.01", "advisor_red": "0.02"},
            {"env_steps": "150", "eval_normalized": "", "advisor_normalized": "", "is_ess": "0.9",
             "advisor_action_gap": "", "red_learner": "0.5", "advisor_red": ""},         # no evaluation: not counted
            {"env_steps": "200", "eval_normalized": "0.3", "advisor_normalized": "0.3", "is_ess": "0.6",
             "advisor_action_gap": "0.5", "red_learner": "0.03", "advisor_red": "0.04"},
            {"env_steps": "300", "eval_normalized": "0.8", "advisor_normalized": "0.7", "is_ess": "0.8",
             "advisor_action_gap": "0.2", "red_learner": "0.3", "advisor_red": "0.4"}]
    got = advisor_lag.run_lag(rows, level=0.6, margin=0.1, late=250)
    assert got["exit"] == 300 and got["evals"] == 2
    assert got["ahead"] == pytest.approx(0.5)
    assert got["is_ess"] == pytest.approx(0.5) and got["advisor_action_gap"] == pytest.approx(0.75)
    assert got["red_learner"] == pytest.approx(0.02) and got["advisor_normalized"] == pytest.approx(0.35)
    assert got["late_red"] == pytest.approx(0.3) and got["late_advisor"] == pytest.approx(0.7)
    never = advisor_lag.run_lag(rows[:3], level=0.6, margin=0.1, late=250)
    assert never["exit"] is None and never["evals"] == 2             # never reached: every evaluation counts

    folder = tmp_path / "rep"
    (folder / "curves").mkdir(parents=True)
    runs = [{"row": "ailo", "algo": "ailo", "task": "hopper", "mismatch": "heavy:2", "seed": 1, "folder": "x"},
            {"row": "gaifo", "algo": "gaifo", "task": "hopper", "mismatch": "heavy:2", "seed": 1, "folder": "y"}]
    with (folder / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(runs[0]))
        w.writeheader()
        w.writerows(runs)
    for run in runs:
        with (folder / "curves" / curve_file(run)).open("w", newline="") as fh:
            w = csv.DictWriter(fh, list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    advisor_lag.main([str(folder), "--late", "250"])
    out = capsys.readouterr().out
    assert "| rep | heavy:2 | ailo | 1 | s1 0 |" in out and "gaifo" not in out.split("|---|")[-1]
    assert "| 0.250 | 0.350 | 0.500 | 0.500 | 0.750 | 0.020 | 0.030 | 0.300 | 0.700 |" in out
    advisor_lag.main([str(folder), "--late", "250", "--every-algo"])
    out = capsys.readouterr().out
    assert "| rep | heavy:2 | gaifo | 1 | s1 0 | 0.250 | 0.350 |" in out and "| rep | heavy:2 | ailo | 1 |" in out
    with (folder / "runs.csv").open("w", newline="") as fh:          # no AILO run left
        w = csv.DictWriter(fh, list(runs[1]))
        w.writeheader()
        w.writerow(runs[1])
    for bad, says in (([str(folder)], "no AILO run"), ([str(tmp_path / "none")], "does not exist")):
        with pytest.raises(SystemExit) as e:
            advisor_lag.main(bad)
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_grid_probe_reads_success_coverage_and_right_moves_of_saved_grid_policies(tmp_path):
    """bench/grid_probe.py: a policy that only moves E never reaches the goal nor an expert cell, and stands
    at the edge once there; one that moves E or N walks a staircase to the goal and puts all its mass on the
    two right moves; one that moves NE stands still on every step; a uniform policy puts 2/8 on the right
    moves; a run of another task is refused."""
    import json

    import grid_probe
    import torch

    from ailo.nets import CategoricalPolicy
    from ailo.policy_io import save_policy

    def run(name, bias, task="grid"):
        folder = tmp_path / "arm" / name
        pol = CategoricalPolicy(10, 8)
        with torch.no_grad():
            last = [m for m in pol.body if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.copy_(torch.tensor(bias, dtype=torch.float32))
        pol.sync_numpy()
        save_policy(folder / "policy", pol, None, {})
        (folder / "config.json").write_text(json.dumps({"train": {"task": task, "mismatch": "nodiag",
                                                                   "algo": "rl", "seed": 0}}))
        (folder / "metrics.json").write_text("{}")
        return folder

    east = grid_probe.probe_run(run("east", [20.0] + [0.0] * 7), episodes=20, seed=0)
    assert east["success"] == 0.0 and east["greedy"] == 0.0 and east["coverage"] == 0.0
    assert east["length"] == 20 and east["learner_right"] > 0.99
    assert east["still"] == 15 / 20                              # 5 moves to the east edge, then 15 stands
    stairs = grid_probe.probe_run(run("stairs", [20.0, 20.0] + [0.0] * 6), episodes=50, seed=0)
    assert stairs["success"] > 0.9 and stairs["length"] < 20 and stairs["coverage"] > 0.2
    assert stairs["learner_right"] > 0.99 and 0 < stairs["still"] < 0.3    # it stands only at an edge
    diagonal = grid_probe.probe_run(run("ne", [0.0] * 4 + [20.0] + [0.0] * 3), episodes=3, seed=0)
    assert diagonal["still"] == 1.0 and diagonal["coverage"] == 0.0    # NE is no move without diagonals
    uniform = grid_probe.probe_run(run("uniform", [0.0] * 8), episodes=5, seed=0)
    assert abs(uniform["learner_right"] - 0.25) < 1e-6
    assert "| arm | rl | 0, 0, 0 |" in grid_probe.table([east, stairs, uniform])
    with pytest.raises(ValueError, match="not grid"):
        grid_probe.probe_run(run("hop", [0.0] * 8, task="hopper"), episodes=1, seed=0)
    with pytest.raises(SystemExit) as e:                         # the command line: one line, exit 2
        grid_probe.main([str(tmp_path / "arm" / "hop"), "--out", str(tmp_path / "probe")])
    assert e.value.code == 2 and not (tmp_path / "probe").exists()


def test_action_probe_measures_how_hard_a_saved_continuous_policy_pushes_against_the_centre_action(tmp_path):
    """bench/action_probe.py: a squashed policy whose mean is 0 applies the bounds' centre, so it matches the
    centre-action row step for step; one whose mean is far past a bound saturates every entry and falls
    sooner on Hopper; the command line writes both files, and refuses a grid-world run in one line."""
    import json

    import action_probe
    import torch

    from ailo.nets import SquashedGaussianPolicy
    from ailo.policy_io import save_policy

    def run(name, bias, task="hopper", mismatch="heavy", obs_dim=11, act_dim=3):
        folder = tmp_path / "arm" / name
        pol = SquashedGaussianPolicy(obs_dim, act_dim, low=[-1.0] * act_dim, high=[1.0] * act_dim)
        with torch.no_grad():
            last = [m for m in pol.body if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.fill_(bias)
        pol.sync_numpy()
        save_policy(folder / "policy", pol, None, {})
        (folder / "config.json").write_text(json.dumps({"train": {"task": task, "mismatch": mismatch,
                                                                   "algo": "bco", "seed": 0}}))
        (folder / "metrics.json").write_text("{}")
        return folder

    still = action_probe.probe_run(run("still", 0.0), 2, seed=5)
    centre = action_probe.probe_centre("hopper", "heavy", 2, seed=5)
    assert still["abs_action"] < 1e-6 and still["saturated"] == 0.0
    assert still["length"] == centre["length"] and abs(still["return"] - centre["return"]) < 1e-6
    push = action_probe.probe_run(run("push", 10.0), 2, seed=5)
    assert push["saturated"] == 1.0 and push["abs_action"] > 0.99 and push["length"] < centre["length"]
    assert "| hopper | heavy | arm | bco | 0, 0 |" in action_probe.table([still, push])
    action_probe.main([str(tmp_path / "arm" / "still"), "--episodes", "1", "--out", str(tmp_path / "probe")])
    assert sorted(p.name for p in (tmp_path / "probe").iterdir()) == ["action_probe.csv", "action_probe.md"]
    grid = run("grid", 0.0, task="grid", mismatch="none", obs_dim=10, act_dim=2)
    with pytest.raises(ValueError, match="not continuous"):
        action_probe.probe_run(grid, 1, seed=0)
    with pytest.raises(SystemExit) as e:                         # the command line: one line, exit 2
        action_probe.main([str(grid), "--out", str(tmp_path / "probe2")])
    assert e.value.code == 2 and not (tmp_path / "probe2").exists()


# the columns of a report's runs.csv that bench's table readers need
REPORT_COLS = ["row", "mismatch", "seed", "final_normalized", "last5_normalized", "final_return", "final_forward",
               "final_length"]


def _write_csv(path, cols, rows):
    """A CSV file with header ``cols``; returns its path."""
    import csv

    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
    return path


def test_curve_diff_finds_a_rerun_identical_but_for_the_clock_and_names_a_column_that_differs(tmp_path, capsys):
    import curve_diff

    cols = ["iteration", "env_steps", "policy_loss", "wall_time", "eval_return", "eval_length"]

    def curve(name, rows):
        return _write_csv(tmp_path / name, cols, rows)

    committed = curve("committed.csv", [[1, 10, 0.5, 1.0, "", ""], [2, 20, 0.25, 2.0, 100.5, 40],
                                        [3, 30, 0.125, 3.0, "", ""], [4, 40, 0.0625, 4.0, 200.25, 80]])
    # a rerun stopped after iteration 2, on a slower clock: identical
    rerun = curve("rerun.csv", [[1, 10, 0.5, 9.0, "", ""], [2, 20, 0.25, 18.0, 100.5, 40]])
    assert curve_diff.main([str(rerun), str(committed)]) == 0
    out = capsys.readouterr().out
    assert "iteration 2: identical in all 5 columns" in out and "1 of 1 shared" in out
    # one digit of one number differs: named
    drift = curve("drift.csv", [[2, 20, 0.25, 2.0, 100.50000001, 40], [4, 40, 0.0625, 4.0, 200.25, 80]])
    assert curve_diff.main([str(drift), str(committed)]) == 1
    out = capsys.readouterr().out
    assert "iteration 2: 1 of 5 columns differ: eval_return" in out and "iteration 4: identical" in out
    # bad input: one line each, exit 2
    early = curve("early.csv", [[1, 10, 0.5, 1.0, "", ""]])
    (tmp_path / "notcurve.csv").write_text("a,b\n1,2\n")
    for bad in ([str(early), str(committed)], [str(tmp_path / "missing.csv"), str(committed)],
                [str(tmp_path / "notcurve.csv"), str(committed)]):
        assert curve_diff.main(bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error:")


def test_screen_table_joins_an_arm_from_two_reports_and_refuses_a_source_that_matches_nothing(tmp_path, capsys):
    import screen_table

    cols = REPORT_COLS

    def report(name, rows):
        return _write_csv(tmp_path / name, cols, rows)

    old = report("old.csv", [["i2l (t=-6)", "heavy:2", 100, 0.8, 0.7, 2700, 1700, 1000],
                             ["i2l (t=-6)", "heavy:2", 101, 0.3, 0.3, 1000, 10, 1000],
                             ["i2l (t=-6)", "heavy:2", 102, 0.9, 0.9, 3000, 2000, 1000],   # not named: left out
                             ["i2l (t=-6)", "drag:2", 100, 0.1, 0.1, 300, 0, 100]])
    new = report("new.csv", [["i2l (lr=1)", "heavy:2", 102, 0.4, 0.5, 1300, 300, 1000],
                             ["i2l (lr=3)", "heavy:2", 100, 0.6, 0.6, 2000, 1000, 1000]])
    arms = [f"default={old}@i2l (t=-6)@heavy:2@100,101", f"default={new}@i2l (lr=1)@heavy:2",
            f"lr 3={new}@i2l (lr=3)@heavy:2"]
    assert screen_table.main([a for spec in arms for a in ("--arm", spec)]) == 0
    out = capsys.readouterr().out.splitlines()
    # seeds 100-101 from the old report, 102 from the new, in seed order; mean 0.5, sample std 0.265
    assert out[2] == ("| default | 100 / 101 / 102 | 0.800 / 0.300 / 0.400 | 0.500 ± 0.265 | 0.700 / 0.300 / 0.500 "
                      "(0.500) | 2,700 / 1,000 / 1,300 | 1,700 / 10 / 300 | 1,000 / 1,000 / 1,000 |")
    assert out[3].startswith("| lr 3 | 100 | 0.600 | 0.600 ± - |")
    for bad in ([f"default={old}@i2l (t=-6)@heavy:2@100,103"],            # seed 103 is not there
                [f"default={old}@i2l@heavy:2"],                              # no such row label
                [f"default={old}@i2l (t=-6)@heavy:2", f"default={new}@i2l (lr=1)@heavy:2"],   # 102 twice
                [f"default={old}"], [f"default={tmp_path / 'none.csv'}@i2l@heavy:2"],
                [f"default={report('dup.csv', [['i2l (lr=1)', 'heavy:2', 102, 0.4, 0.5, 1300, 300, 1000]] * 2)}"
                 f"@i2l (lr=1)@heavy:2"]):                                   # one report, one run twice
        assert screen_table.main([a for spec in bad for a in ("--arm", spec)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error:")


def test_screen_table_pools_one_seed_across_mismatches_and_refuses_a_run_twice(tmp_path, capsys):
    import screen_table

    cols = REPORT_COLS
    grid = _write_csv(tmp_path / "grid.csv", cols, [["bco", "heavy:2", 0, 0.1, 0.2, 400, 10, 90],
                                                   ["bco", "heavy:2", 1, 0.3, 0.2, 900, 20, 200],
                                                   ["bco", "drag:2", 0, 0.5, 0.5, 1600, 30, 300],
                                                   ["bco", "drag:2", 1, 0.7, 0.8, 2200, 40, 400]])
    arms = [f"default={grid}@bco@heavy:2", f"default={grid}@bco@drag:2"]
    assert screen_table.main([a for spec in arms for a in ("--arm", spec)]) == 0
    out = capsys.readouterr().out.splitlines()
    # one row per mismatch (seeds 0 and 1 in each), then the four runs pooled: mean 0.4, sample std 0.258
    assert out[2] == ("| default @ heavy:2 | 0 / 1 | 0.100 / 0.300 | 0.200 ± 0.141 | 0.200 / 0.200 (0.200) | "
                      "400 / 900 | 10 / 20 | 90 / 200 |")
    assert out[3].startswith("| default @ drag:2 | 0 / 1 | 0.500 / 0.700 | 0.600 ± 0.141 |")
    assert out[4] == "| default, pooled | 4 runs | | 0.400 ± 0.258 | (0.425) | | | |"
    assert len(out) == 5
    # the same mismatch and seed from two sources is refused; the same seed under another mismatch was not
    assert screen_table.main(["--arm", f"default={grid}@bco@heavy:2", "--arm", f"default={grid}@bco@heavy:2@1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "seed 1 under heavy:2 from two sources" in err


def test_screen_table_reads_each_arm_against_one_by_rule_1_and_refuses_an_unknown_one(tmp_path, capsys):
    import screen_table

    cols = REPORT_COLS
    rows = [["d", "heavy:2", 0, 0.40, 0.40, 0, 0, 1000], ["d", "heavy:2", 1, 0.50, 0.50, 0, 0, 1000],
            ["d", "drag:2", 0, 0.90, 0.90, 0, 0, 1000], ["d", "drag:2", 1, 0.92, 0.92, 0, 0, 1000],
            # above by 0.45 on heavy against a larger std of 0.071, last 5 above too: a lead
            ["up", "heavy:2", 0, 0.89, 0.89, 0, 0, 1000], ["up", "heavy:2", 1, 0.91, 0.91, 0, 0, 1000],
            # below by 0.5 on drag against 0.014: a loss
            ["up", "drag:2", 0, 0.40, 0.40, 0, 0, 1000], ["up", "drag:2", 1, 0.42, 0.42, 0, 0, 1000],
            # above by more than the std, but its last 5 is lower: a tie that says why
            ["late", "heavy:2", 0, 0.89, 0.10, 0, 0, 1000], ["late", "heavy:2", 1, 0.91, 0.10, 0, 0, 1000],
            ["light", "light:0.5", 0, 0.9, 0.9, 0, 0, 1000]]                  # no mismatch shared with default
    grid = _write_csv(tmp_path / "runs.csv", cols, rows)
    arms = [f"default={grid}@d@heavy:2", f"default={grid}@d@drag:2", f"up={grid}@up@heavy:2",
            f"up={grid}@up@drag:2", f"late={grid}@late@heavy:2", f"light={grid}@light@light:0.5"]
    assert screen_table.main([a for spec in arms for a in ("--arm", spec)] + ["--against", "default"]) == 0
    out = capsys.readouterr().out.splitlines()
    read = out[out.index("") + 3:]
    assert read[0] == "| up | default | heavy:2 | 2 vs 2 | +0.450 | 0.071 | +0.450 | lead |"
    assert read[1] == "| up | default | drag:2 | 2 vs 2 | -0.500 | 0.014 | -0.500 | loss |"
    # pooled over both mismatches: 0.655 against 0.680, inside the larger std
    assert read[2].startswith("| up | default | pooled | 4 vs 4 | -0.025 |") and read[2].endswith("| tie (below) |")
    # late spans heavy only, so it is read there alone, with no pooled row
    assert read[3] == "| late | default | heavy:2 | 2 vs 2 | +0.450 | 0.071 | -0.350 | tie (above; last 5 not above) |"
    assert read[4] == "| light | default | - | - | | | | no mismatch in common |"
    assert len(read) == 5
    for bad in (["--arm", f"default={grid}@d@heavy:2", "--arm", f"up={grid}@up@heavy:2", "--against", "nope"],
                ["--arm", f"default={grid}@d@heavy:2", "--against", "default"]):
        assert screen_table.main(bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: --against")


def test_ranking_reads_the_method_against_the_best_other_per_mismatch_and_refuses_bad_input(tmp_path, capsys):
    import ranking

    cols = REPORT_COLS
    rows = [["ailo", "heavy:2", 0, 0.9, 0.9, 0, 0, 1000], ["ailo", "heavy:2", 1, 0.7, 0.7, 0, 0, 1000],
            ["vail", "heavy:2", 0, 0.5, 0.6, 0, 0, 1000], ["vail", "heavy:2", 1, 0.6, 0.6, 0, 0, 1000],
            ["gaifo", "heavy:2", 0, 0.2, 0.2, 0, 0, 400], ["gaifo", "heavy:2", 1, 0.4, 0.4, 0, 0, 400],
            ["gaifo", "heavy:2", 2, 0.9, 0.9, 0, 0, 1000],                   # only gaifo ran seed 2: not read
            ["ailo", "light:0.5", 0, 0.80, 0.8, 0, 0, 1000], ["ailo", "light:0.5", 1, 0.90, 0.9, 0, 0, 1000],
            ["vail", "light:0.5", 0, 0.95, 0.9, 0, 0, 1000], ["vail", "light:0.5", 1, 0.85, 0.9, 0, 0, 1000],
            ["gaifo", "light:0.5", 0, 0.10, 0.1, 0, 0, 100], ["gaifo", "light:0.5", 1, 0.20, 0.2, 0, 0, 100]]
    grid = _write_csv(tmp_path / "runs.csv", cols, rows)
    assert ranking.main([str(grid), "--method", "ailo"]) == 0
    out = capsys.readouterr().out.splitlines()
    heavy = next(line for line in out if line.startswith("| heavy:2"))
    light = next(line for line in out if line.startswith("| light:0.5"))
    # heavy: ailo 0.8 ± 0.141 against vail 0.55 ± 0.071 on seeds 0-1: +0.25, above the larger std (0.141)
    assert heavy.startswith("| heavy:2 | 0, 1 | 0.800 ± 0.141 (0.800) | 0.550 ± 0.071 (0.600) | 0.300 ± 0.141 ")
    assert "| vail | +0.250 | 0.141 | lead | +0.400 / +0.100 | +0.250 ± 0.212 | 2 of 2 |" in heavy
    # light: ailo 0.85 against vail 0.90, both std 0.071: below inside the spread
    assert "| vail | -0.050 | 0.071 | tie (below) | -0.150 / +0.050 | -0.050 ± 0.141 | 1 of 2 |" in light
    assert "ailo at or above the best other on 1 of 2; leads on 1, loses on 0" in "\n".join(out)
    assert "- heavy:2: ailo lacks seed 2" in out and "- heavy:2: vail lacks seed 2" in out
    # a seed block and one compared row: gaifo is the best other now, and ailo leads on light by far
    assert ranking.main([str(grid), "--method", "ailo", "--against", "gaifo", "--seeds", "0,1",
                         "--mismatch", "light:0.5"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("### seeds 0, 1") and "| gaifo | +0.700 | 0.071 | lead |" in out and "heavy" not in out
    # the reading's edges
    assert ranking.verdict(0.1, 0.1) == "tie (above)" and ranking.verdict(-0.2, 0.1) == "loss"
    assert ranking.verdict(0.0, None) == "tie (above)" and ranking.verdict(-0.01, None) == "loss"
    # bad input: one line each, exit 2
    dup = _write_csv(tmp_path / "dup.csv", cols, rows[:1])
    for bad in ([str(grid), "--method", "bco"], [str(grid), "--method", "ailo", "--against", "ailo"],
                [str(grid), "--method", "ailo", "--against", "i2l"],
                [str(grid), "--method", "ailo", "--seeds", "2"],             # no seed every row finished
                [str(grid), "--method", "ailo", "--seeds", "0-2"],
                [str(grid), str(dup), "--method", "ailo"], [str(tmp_path / "none.csv"), "--method", "ailo"]):
        assert ranking.main(bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error:")


def test_kept_curves_rebuild_a_report_folder_that_ailo_report_reads_and_check_it_against_run_folders(tmp_path, capsys):
    import csv

    import kept_curves
    from ailo.stages.report import report

    cols = ["iteration", "env_steps", "eval_return", "eval_return_std", "eval_normalized", "eval_forward",
            "eval_length", "advisor_return", "advisor_normalized"]

    def curve(evals):   # one evaluation every other iteration, as `ailo train --eval-every 2` writes
        rows = []
        for i, e in enumerate(evals):
            rows.append([2 * i + 1, 2048 * (2 * i + 1), "", "", "", "", "", "", ""])
            rows.append([2 * i + 2, 2048 * (2 * i + 2), 100 * e, 5.0, e, 60 * e, 1000, 90 * e, 0.9 * e])
        return rows

    kept = tmp_path / "partial"
    kept.mkdir()
    _write_csv(kept / "ailo-heavy-s0_default.csv", cols, curve([0.1, 0.2, 0.3, 0.4, 0.5, 0.8]))
    _write_csv(kept / "ailo-heavy-s0_const.csv", cols, curve([0.1, 0.3]))
    _write_csv(kept / "vail-heavy-s0_default.csv", cols, curve([0.2, 0.6]))
    out = tmp_path / "kept"
    ref_cols = ["row", "algo", "task", "mismatch", "seed", "env_steps", "final_normalized", "final_return",
                "final_return_std", "final_forward", "final_length", "advisor_normalized", "advisor_return"]
    ref = _write_csv(tmp_path / "ref.csv", ref_cols, [["ailo", "ailo", "hopper", "heavy:2", 0, 24576, 0.8, 80.0, 5.0,
                                                        48.0, 1000.0, 0.9 * 0.8, 72.0]])
    assert kept_curves.main([str(kept), "--task", "hopper", "--out", str(out), "--check", str(ref)]) == 0
    assert "1 runs compared, equal in" in capsys.readouterr().out
    rows = {r["row"]: r for r in csv.DictReader((out / "runs.csv").open())}
    assert set(rows) == {"ailo", "ailo (grid=const)", "vail"} and rows["vail"]["mismatch"] == "heavy:2"
    assert float(rows["ailo"]["final_normalized"]) == 0.8 and rows["ailo"]["env_steps"] == "24576"
    assert len(list(csv.DictReader((out / "curves" / "hopper_heavy-2_ailo_s0.csv").open()))) == 6  # evaluations only
    plain = tmp_path / "plain"
    plain.mkdir()
    assert out.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777      # the usual mode, not a temp folder's
    # ailo report takes the folder for its runs: the tag is the variant, the last-5 mean comes from the curve
    summary_out = tmp_path / "report"
    report([out], summary_out, title="kept")
    got = {r["row"]: r for r in csv.DictReader((summary_out / "runs.csv").open())}
    assert set(got) == {"ailo (grid=default)", "ailo (grid=const)", "vail"}
    assert float(got["ailo (grid=default)"]["last5_normalized"]) == pytest.approx(0.44)
    assert float(got["ailo (grid=const)"]["final_normalized"]) == 0.3
    # a reference that differs is reported, exit 1; --tags keeps only some tags
    off = _write_csv(tmp_path / "off.csv", ref_cols, [["ailo", "ailo", "hopper", "heavy:2", 0, 24576, 0.79, 80.0,
                                                        5.0, 48.0, 1000.0, 0.9 * 0.8, 72.0]])
    assert kept_curves.main([str(kept), "--task", "hopper", "--check", str(off)]) == 1
    assert "final_normalized 0.8 (kept) != 0.79" in capsys.readouterr().out
    assert kept_curves.main([str(kept), "--task", "hopper", "--tags", "const", "--out", str(out), "--force"]) == 0
    assert [r["row"] for r in csv.DictReader((out / "runs.csv").open())] == ["ailo (grid=const)"]
    assert kept_curves.main([str(kept), "--task", "hopper", "--match", "vail-*", "--out", str(out), "--force"]) == 0
    assert [r["row"] for r in csv.DictReader((out / "runs.csv").open())] == ["vail"]
    capsys.readouterr()
    # bad input: one line, exit 2, nothing written or replaced
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    bad_name = tmp_path / "bad_name"
    bad_name.mkdir()
    _write_csv(bad_name / "ailo-heavy-s0.csv", cols, curve([0.1]))
    no_eval = tmp_path / "no_eval"
    no_eval.mkdir()
    _write_csv(no_eval / "ailo-heavy-s0_default.csv", cols, curve([0.1])[:1])
    before = (out / "runs.csv").read_text()
    for bad in ([str(kept), "--task", "hopper", "--out", str(out)],                  # exists, no --force
                [str(kept), "--task", "hopper", "--out", str(mine), "--force"],      # holds a file of the user's
                [str(bad_name), "--task", "hopper", "--out", str(tmp_path / "x")],
                [str(no_eval), "--task", "hopper", "--out", str(tmp_path / "x")],
                [str(kept), "--task", "hopper"], [str(kept), "--task", "cheetah", "--out", str(tmp_path / "x")],
                [str(kept), "--task", "hopper", "--check", str(ref) + "@frozen"],
                [str(kept), "--task", "hopper", "--match", "bco-*", "--out", str(tmp_path / "x")],
                [str(tmp_path / "none"), "--task", "hopper", "--out", str(tmp_path / "x")]):
        assert kept_curves.main(bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error:"), err
    assert (out / "runs.csv").read_text() == before and (mine / "notes.txt").read_text() == "keep me"
    assert not (tmp_path / "x").exists() and sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_advice_trace_reads_the_advice_at_each_step_and_counts_it_by_outcome(tmp_path, capsys):
    """bench/advice_trace.py: the signals are read at the first evaluation at or after each step (the last row
    past the end); runs are classed gait / shuffle / standing / falls by their final evaluation; the summary
    counts the runs whose last advice is above the threshold in each class; bad input is refused with exit 2."""
    import csv

    import advice_trace
    from ailo.stages.report import curve_file

    def curve(advice_late):
        return [{"env_steps": "100", "eval_normalized": "0.3", "f_advice": "0.05", "advisor_action_gap": "1.0",
                 "advisor_log_std": "-0.1"},
                {"env_steps": "150", "eval_normalized": "", "f_advice": "9", "advisor_action_gap": "9",
                 "advisor_log_std": "9"},                                  # no evaluation: never read
                {"env_steps": "200", "eval_normalized": "0.4", "f_advice": advice_late, "advisor_action_gap": "1.5",
                 "advisor_log_std": "-0.2"}]

    assert [r["env_steps"] for r in advice_trace.at_steps(curve("1"), [0, 120, 200, 10_000])] == \
        ["100", "200", "200", "200"]
    base = {"algo": "ailo", "task": "hopper", "mismatch": "heavy:2", "standing": "False", "final_normalized": "0.4",
            "folder": "x", "row": "ailo"}
    runs = [{**base, "seed": 0, "final_forward": "1900", "final_length": "1000"},                     # gait
            {**base, "seed": 1, "final_forward": "380", "final_length": "1000"},                      # shuffle
            {**base, "seed": 2, "final_forward": "40", "final_length": "1000", "standing": "True"},  # standing
            {**base, "seed": 3, "final_forward": "100", "final_length": "200"},                       # falls
            {**base, "seed": 4, "final_forward": "300", "final_length": "1000", "algo": "gaifo", "row": "gaifo"}]
    assert [advice_trace.outcome(r, 1500, 990) for r in runs[:4]] == ["gait", "shuffle", "standing", "falls"]
    folder = tmp_path / "rep"
    (folder / "curves").mkdir(parents=True)
    with (folder / "runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(runs[0]))
        w.writeheader()
        w.writerows(runs)
    for run, late in zip(runs, ("0.0", "1.2", "0.9", "0.1", "5")):
        with (folder / "curves" / curve_file(run)).open("w", newline="") as fh:
            w = csv.DictWriter(fh, list(curve(late)[0]))
            w.writeheader()
            w.writerows(curve(late))
    advice_trace.main([str(folder), "--at", "100,1000"])
    out = capsys.readouterr().out
    # advice 1.2 > 0.3 with the learner at 0.4 < 0.5 at 200 steps: warned there; 0.9 on standing too
    assert "| rep | heavy:2 | ailo | 1 | 0.40 | 380 | shuffle | 0 | 0.05 | 1.00 | -0.10 | 1.20 | 1.50 | -0.20 |" in out
    assert "| rep | heavy:2 | ailo | 0 | 0.40 | 1900 | gait | - |" in out
    assert "| rep | heavy:2 | ailo | 0 of 1 | 1 of 1 | 1 of 1 | 0 of 1 | 0 of 1 | 2 of 3 |" in out and "gaifo" not in out
    assert advice_trace.warned(curve("1.2"), warn=0.3, below=0.5) == 200
    assert advice_trace.warned(curve("1.2"), warn=0.3, below=0.35) is None         # the learner is at 0.4 by then
    advice_trace.main([str(folder), "--at", "1000", "--advice", "1.0"])
    assert "| rep | heavy:2 | ailo | 0 of 1 | 1 of 1 | 0 of 1 | 0 of 1 | 0 of 1 | 2 of 3 |" in capsys.readouterr().out
    for bad, says in (([str(folder), "--at", "x"], "is not a list"), ([str(folder), "--at", ","], "names no"),
                      ([str(tmp_path / "none")], "does not exist")):
        with pytest.raises(SystemExit) as e:
            advice_trace.main(bad)
        assert e.value.code == 2 and says in capsys.readouterr().err
