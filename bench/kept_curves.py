"""A report folder from kept curves: runs whose folders are gone but whose whole ``curve.csv`` was committed.

A grid keeps each run's ``curve.csv`` as it ends (``results/<grid>/partial/``), named after the benchmark's run
folder and the grid's tag: ``<algo>-<mismatch>-s<seed>_<tag>.csv`` (``ailo-heavy-s3_const.csv``). When the run
folders are lost (a machine restart wipes ``runs/``), this rebuilds from those files what ``ailo report``
accepts in place of run folders: a ``runs.csv`` and ``curves/``. Each run's final numbers are its curve's last
evaluation row (the learner's and, for AILO, the advisor's normalized and absolute return, return std,
forward part, episode length), which is the evaluation ``ailo train`` writes into ``metrics.json`` at the end;
``curves/`` holds the evaluation rows, as a report keeps them. A run's settings are its tag
(``{"grid": "const"}``) and its row label the algorithm, with the tag beside it for a tag other than
``default`` (``ailo (grid=const)``), as ``ailo report`` labels variants.

    python bench/kept_curves.py results/hopper_six_seeds/partial --task hopper --out /tmp/kept
    ailo report /tmp/kept --out results/hopper_six_seeds/comparison --force

``--check RUNS_CSV[@TAG]`` compares the rebuilt runs of one tag (``default`` when left out) with a report
written from the run folders themselves (same algorithm, mismatch and seed): every final number (the learner's
and the advisor's) and the env steps must be equal, else exit status 1 (the last-5 means are the report's, from
``curves/``). ``--tags`` keeps only some tags, ``--match 'ailo-heavy-*'`` only the files that fit. Bad input (a name that is not
``<algo>-<mismatch>-s<seed>_<tag>.csv``, a curve without an evaluation, one run twice, an existing ``--out``
without ``--force``) is refused in one line with exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
import sys
from fnmatch import fnmatch
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

NAME = re.compile(r"^(?P<algo>[a-z0-9]+)-(?P<mismatch>[a-z]+(?::[0-9.]+)?)-s(?P<seed>[0-9]+)_(?P<tag>[A-Za-z0-9-]+)\.csv$")
#: runs.csv column -> the curve column its final value is read from
FINAL = {"final_normalized": "eval_normalized", "final_return": "eval_return", "final_return_std": "eval_return_std",
         "final_forward": "eval_forward", "final_length": "eval_length", "advisor_normalized": "advisor_normalized",
         "advisor_return": "advisor_return"}
#: numbers a --check compares (the last-5 means are recomputed by the report from curves/)
CHECKED = ("final_normalized", "final_return", "final_return_std", "final_forward", "final_length",
           "advisor_normalized", "advisor_return", "env_steps")


def kept_runs(folder: Path, task: str, tags: set[str] | None = None,
              match: list[str] | None = None) -> list[tuple[dict, list[dict]]]:
    """``(runs.csv row, evaluation rows)`` of every kept curve in ``folder`` (of ``tags``, and with a name that
    one of the ``match`` patterns fits, where given)."""
    from ailo.errors import AiloError
    from ailo.stages.report import _num, evaluation_rows, read_report_csv
    from ailo.tasks import parse_mismatch

    if not folder.is_dir():
        raise SystemExit(f"error: {folder} is not a folder: pass the folder of kept curves (partial/)")
    out, seen = [], {}
    for path in sorted(folder.glob("*.csv")):
        m = NAME.match(path.name)
        if not m:
            raise SystemExit(f"error: {path} is not named <algo>-<mismatch>-s<seed>_<tag>.csv: rename it or move it "
                             f"out of {folder}")
        if (tags is not None and m["tag"] not in tags) or (match and not any(fnmatch(path.name, p) for p in match)):
            continue
        try:
            mismatch = str(parse_mismatch(m["mismatch"], task))
            rows = read_report_csv(path)
        except AiloError as e:
            raise SystemExit(f"error: {path}: {e}") from None
        evals = evaluation_rows(rows)
        if not evals:
            raise SystemExit(f"error: {path} has no evaluation row: keep the curve.csv of a finished run")
        key = (m["algo"], mismatch, int(m["seed"]), m["tag"])
        if key in seen:
            raise SystemExit(f"error: {path} and {seen[key]} are the same run: keep one")
        seen[key] = path
        last = evals[-1]
        label = m["algo"] if m["tag"] == "default" else f"{m['algo']} (grid={m['tag']})"
        row = {"row": label, "task": task, "mismatch": mismatch, "algo": m["algo"], "seed": int(m["seed"]),
               "env_steps": last["env_steps"], "settings": json.dumps({"grid": m["tag"]}), "folder": str(path)}
        row.update({col: last[src] for col, src in FINAL.items() if _num(last.get(src)) is not None})
        out.append((row, evals))
    if not out:
        raise SystemExit(f"error: {folder} holds no kept curve" + (f" of tag {', '.join(sorted(tags))}" if tags else "")
                         + (f" named like {' or '.join(match)}" if match else "")
                         + ": pass the folder the grid kept its curves in")
    return out


def write(runs: list[tuple[dict, list[dict]]], out: Path, force: bool) -> None:
    """``out``/runs.csv and ``out``/curves/, built beside ``out`` and moved into place whole."""
    from ailo.checkpoint import atomic_dir
    from ailo.stages.report import curve_file, evaluation_csv

    if out.exists() and not force:
        raise SystemExit(f"error: {out} exists: pass --force to replace it, or another --out")
    if out.exists() and (not out.is_dir() or {p.name for p in out.iterdir()} - {"runs.csv", "curves"}):
        raise SystemExit(f"error: {out} holds more than this script writes (runs.csv, curves/): pass another --out")
    names: dict[str, str] = {}
    for row, _ in runs:
        name = curve_file({k: str(v) for k, v in row.items()})
        if name in names:
            raise SystemExit(f"error: {row['folder']} and {names[name]} would both be curves/{name}: keep one")
        names[name] = row["folder"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["row", "algo", "task", "mismatch", "seed", "env_steps", *FINAL, "settings",
                                        "folder"], restval="")
    w.writeheader()
    with atomic_dir(out) as tmp:
        (tmp / "curves").mkdir()
        for name, (row, evals) in zip(names, runs):
            w.writerow(row)
            (tmp / "curves" / name).write_text(evaluation_csv(evals))
        (tmp / "runs.csv").write_text(buf.getvalue())


def check(runs: list[tuple[dict, list[dict]]], spec: str) -> tuple[int, list[str]]:
    """(runs compared, differences) between the rebuilt runs of the spec's tag and a report's ``runs.csv``."""
    from ailo.errors import AiloError
    from ailo.stages.report import _num, read_report_csv

    path, _, tag = spec.partition("@")
    tag = tag or "default"
    try:
        ref = read_report_csv(path)
    except AiloError as e:
        raise SystemExit(f"error: --check {spec}: {e}") from None
    ours = {(r["algo"], r["mismatch"], str(r["seed"])): r for r, _ in runs if json.loads(r["settings"])["grid"] == tag}
    compared, diffs = 0, []
    for r in ref:
        mine = ours.get((r.get("algo"), r.get("mismatch"), r.get("seed")))
        if mine is None:
            continue
        compared += 1
        for col in CHECKED:
            a, b = _num(mine.get(col)), _num(r.get(col))
            if a != b:
                diffs.append(f"{r['algo']} {r['mismatch']} seed {r['seed']}: {col} {a} (kept) != {b} ({path})")
    if not compared:
        raise SystemExit(f"error: --check {spec}: no run of tag {tag!r} is in {path}: check the tag and the file")
    return compared, diffs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="the folder of kept curves (<algo>-<mismatch>-s<seed>_<tag>.csv)")
    p.add_argument("--task", required=True, help="the task the runs trained on, e.g. hopper")
    p.add_argument("--out", type=Path, help="the report folder to write (runs.csv, curves/)")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--tags", help="comma-separated tags to keep (all if left out)")
    p.add_argument("--match", action="append", help="keep only files whose name fits this pattern (repeat: any)")
    p.add_argument("--check", action="append", default=[], help="RUNS_CSV[@TAG]: compare with a report's runs")
    args = p.parse_args(argv)
    try:
        if args.out is None and not args.check:
            raise SystemExit("error: nothing to do: pass --out DIR, --check RUNS_CSV[@TAG], or both")
        from ailo.errors import AiloError
        from ailo.tasks import get_task

        try:
            get_task(args.task)
        except AiloError as e:
            raise SystemExit(f"error: {e}") from None
        tags = {t.strip() for t in args.tags.split(",") if t.strip()} if args.tags else None
        runs = kept_runs(args.folder, args.task, tags, args.match)
        results = [(spec, *check(runs, spec)) for spec in args.check]
        if args.out is not None:
            write(runs, args.out, args.force)
            print(f"{args.out}: {len(runs)} runs (runs.csv, curves/)")
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    bad = 0
    for spec, n, diffs in results:
        print(f"--check {spec}: {n} runs compared, " + ("equal in " + ", ".join(CHECKED) if not diffs
                                                      else f"{len(diffs)} differences"))
        for d in diffs:
            print("  " + d)
        bad += bool(diffs)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
