"""Stage ``report``: tables, per-run evaluation curves and learning-curve figures from training runs.

Input: run folders written by ``ailo train`` (each with ``metrics.json``, ``curve.csv`` and
``config.json``), and earlier reports: a folder holding a report's ``runs.csv`` and ``curves/`` stands
for the runs in it (their numbers from ``runs.csv``, their evaluations from ``curves/``, their row
label as it was there), so reports made on several machines, or before the run folders were gone,
merge into one. Output folder (other files in it are left alone; each output file is replaced
atomically):

* ``report.md`` and ``table.csv``: one row per task, mismatch, algorithm and variant, over its
  seeds: the final evaluation normalized and absolute, the mean of the last evaluations, the
  forward-progress part of the return, how many seeds only survive, and every extra policy an
  algorithm evaluates (AILO's advisor). Spreads are sample standard deviations (ddof 1) over seeds.
* ``runs.csv``: the same numbers for every run, with the settings it was trained with (JSON, so a
  later merge tells variants apart), and ``curves/<run>.csv``: each run's evaluation rows, so every
  number in the table can be recomputed from the committed files;
* ``curves_<task>_<mismatch>.png``: evaluation return over env steps per algorithm (mean over seeds,
  band = min-max), extra policies dotted;
* ``summary.json``.

Runs that differ in more than the seed are separate rows, labelled with the settings that differ.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from ailo.algorithms import algorithm_names, get_algorithm
from ailo.checkpoint import atomic_files, write_json
from ailo.config import values_before
from ailo.errors import AiloError
from ailo.evaluation import only_survives
from ailo.outputs import claim_folder, write_owner
from ailo.tasks import get_task
from ailo.trainer import checkpoint_entropy_target

#: Evaluations averaged for the "last evaluations" column.
LAST_K = 5


def _expand(paths: list[Path]) -> list[Path]:
    """Run folders as given; a folder that is not a run stands for every run below it."""
    out = []
    for p in paths:
        if (p / "metrics.json").is_file() or not p.is_dir() or _is_report(p):
            out.append(p)
            continue
        found = sorted(m.parent for m in p.rglob("metrics.json") if (m.parent / "curve.csv").is_file())
        if not found:
            raise AiloError(f"{p} holds no finished training run (no metrics.json/curve.csv below it): pass folders "
                            f"written by `ailo train`")
        out.extend(found)
    return out


def _is_report(folder: Path) -> bool:
    return (folder / "runs.csv").is_file() and (folder / "curves").is_dir() and not (folder / "metrics.json").exists()


#: runs.csv column -> the metrics.json key it holds (written by _run_row, read back by _read_report)
_FROM_RUNS_CSV = {"env_steps": "env_steps", "expert_return": "expert_return_mean",
                  "final_normalized": "final_eval_normalized", "final_return": "final_eval_return",
                  "final_return_std": "final_eval_return_std", "final_forward": "final_eval_forward",
                  "final_length": "final_eval_length"}


def read_report_csv(path: str | Path) -> list[dict]:
    """The rows of ``path``, a CSV file of a report (``runs.csv``, a curve in ``curves/``); an
    :class:`AiloError` of one line if it is missing or corrupt. Scripts that read committed results
    use it."""
    path = Path(path)
    if not path.is_file():
        raise AiloError(f"{path} is missing: pass the whole report folder `ailo report` wrote")
    try:
        return list(csv.DictReader(io.StringIO(path.read_text())))
    except (UnicodeDecodeError, csv.Error) as e:
        raise AiloError(f"{path} is corrupt ({str(e).splitlines()[0][:60]}): pass the report as "
                        f"`ailo report` wrote it, or its run folders") from None


def _require(folder: Path, row: dict, keys: tuple) -> None:
    """Refuse a ``runs.csv`` row of a report folder that lacks one of ``keys``."""
    missing = [k for k in keys if not row.get(k)]
    if missing:
        raise AiloError(f"{folder}/runs.csv has a row without {missing[0]!r}: pass a report written by `ailo report`")


def _read_report(folder: Path) -> list[dict]:
    """The runs of an earlier report: each as a run folder's data, with its row label kept."""
    runs = []
    for r, curve in report_curves(folder):
        _require(folder, r, ("algo", "folder"))
        if not curve.is_file():
            raise AiloError(f"{folder}: runs.csv lists {r['row']} seed {r['seed']} on {r['task']} {r['mismatch']} "
                            f"but {curve.name} is not in curves/: pass the whole report folder")
        if not r["seed"].isdigit():
            raise AiloError(f"{folder}/runs.csv has the seed {r['seed']!r}: pass a report written by `ailo report`")
        metrics = {"task": r["task"], "mismatch": r["mismatch"], "algo": r["algo"], "seed": int(r["seed"])}
        for col, key in _FROM_RUNS_CSV.items():
            if _num(r.get(col)) is not None:
                metrics[key] = int(float(r[col])) if col == "env_steps" else float(r[col])
        for col in r:   # extra policies (AILO's advisor): <name>_normalized and <name>_return
            name = col[:-len("_normalized")]
            if col.endswith("_normalized") and col not in ("final_normalized", f"last{LAST_K}_normalized"):
                for part in ("normalized", "return"):
                    if _num(r.get(f"{name}_{part}")) is not None:
                        metrics[f"final_{name}_{part}"] = float(r[f"{name}_{part}"])
        label = row_label(r)
        run = {"folder": r["folder"], "metrics": metrics, "rows": read_report_csv(curve),
               "settings": label_settings(label), "label": label, "partial": True, "versions": {}}
        if r.get("versions"):
            kept = _json_cell(folder, r, "versions", lambda v: isinstance(v, dict))
            run["versions"] = {str(k): str(v) for k, v in kept.items()}
        if r.get("settings"):       # every setting the run was trained with (reports written since they are kept)
            full = _json_cell(folder, r, "settings",
                              lambda v: isinstance(v, dict) and all(isinstance(x, str) for x in v.values()))
            run.update(settings=full, partial=False)
        runs.append(run)
    return runs


def _json_cell(folder: Path, r: dict, column: str, valid) -> dict:
    """The JSON object in ``runs.csv``'s ``column`` of row ``r``; a cell that does not parse or fails
    ``valid`` is refused in one line."""
    try:
        value = json.loads(r[column])
    except json.JSONDecodeError:
        value = None
    if not valid(value):
        raise AiloError(f"{folder}/runs.csv has a corrupt {column} cell for {r['row']} seed {r['seed']}: "
                        f"pass the report as `ailo report` wrote it, or its run folders")
    return value


def _read_run(folder: Path) -> dict:
    metrics_path, curve_path = folder / "metrics.json", folder / "curve.csv"
    if not metrics_path.is_file() or not curve_path.is_file():
        raise AiloError(f"{folder} is not a finished training run (no metrics.json/curve.csv): pass folders "
                        f"written by `ailo train`")
    try:
        metrics = json.loads(metrics_path.read_text())
        rows = list(csv.DictReader(io.StringIO(curve_path.read_text())))
    except (json.JSONDecodeError, UnicodeDecodeError, csv.Error) as e:
        raise AiloError(f"{folder}: metrics.json or curve.csv is corrupt ({str(e).splitlines()[0][:60]}): "
                        f"rerun the training or leave the folder out") from None
    missing = [k for k in ("task", "mismatch", "algo", "seed") if not isinstance(metrics, dict) or k not in metrics]
    if missing:
        raise AiloError(f"{folder}/metrics.json lacks {missing[0]!r}: pass folders written by `ailo train`")
    conf = _config(folder)
    settings = _settings(conf)
    if settings.get("ppo.entropy-target") == "null":
        # written before config.json held the applied target: label the run with the target it was trained
        # with, so it groups with the newer runs at that number (the checkpoint's fingerprint holds it)
        try:
            trained = checkpoint_entropy_target(folder / "checkpoint", metrics["task"], metrics["mismatch"])
        except AiloError:
            trained = None                            # an unreadable checkpoint: the run keeps its label
        if trained is not None:
            settings["ppo.entropy-target"] = json.dumps(trained)
    return {"folder": str(folder), "metrics": metrics, "rows": rows, "settings": settings,
            "versions": _versions(conf)}


def _config(folder: Path) -> dict | None:
    """A run's ``config.json``, parsed (None if there is none or it is not a JSON object)."""
    try:
        conf = json.loads((folder / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return conf if isinstance(conf, dict) else None


def _versions(conf: dict | None) -> dict:
    """The library versions a run was trained with (its config's ``library_versions``; {} for a run
    written before runs recorded them)."""
    found = (conf or {}).get("library_versions")
    return {str(k): str(v) for k, v in found.items()} if isinstance(found, dict) else {}


def versions_line(data: list[dict]) -> str:
    """One line for a report: the library versions its runs were trained with, and the runs that
    differ (the same settings and seed need not give the same numbers under another MuJoCo or PyTorch)."""
    seen = [d.get("versions") or {} for d in data]
    recorded = [v for v in seen if v]
    if not recorded:
        return "Library versions: not recorded by these runs."
    keys = sorted({k for v in recorded for k in v})
    varying = [k for k in keys if len({v.get(k, "?") for v in recorded}) > 1]
    same = ", ".join(f"{k} {recorded[0][k]}" for k in keys if k not in varying and k in recorded[0])
    unknown = f"; not recorded by {len(seen) - len(recorded)} of {len(seen)} runs" if len(recorded) < len(seen) else ""
    if not varying:
        return f"Library versions: {same} (every run that recorded them){unknown}."
    counts = Counter(", ".join(f"{k} {v.get(k, '?')}" for k in varying) for v in recorded)
    split = "; ".join(f"{combo} ({n} run{'s' if n > 1 else ''})" for combo, n in sorted(counts.items()))
    return (f"**Runs differ in library versions**: {split}; the same elsewhere: {same or '-'}{unknown}. "
            f"A seeded run under other versions need not repeat its numbers bit for bit.")


def _settings(conf: dict | None) -> dict:
    """What a run was trained with, apart from its task, mismatch, algorithm and seed: its PPO
    settings, step budget and algorithm settings (from its ``config.json``, :func:`_config`; {} if
    there is none)."""
    if conf is None:
        return {}
    train = conf.get("train", {})
    flat = {"steps": train.get("steps")}
    flat.update({f"ppo.{k.replace('_', '-')}": v for k, v in (train.get("ppo") or {}).items() if k != "env_workers"})
    params = conf.get("algo_params")
    if params:
        # a run written before a setting existed ran with that setting's ``before`` value
        # (what its checkpoint resumes with), so it groups with the newer runs at that value
        params = {**_before_of(train.get("algo")), **params}
    flat.update({k.replace("_", "-"): v for k, v in (params or {}).items()})
    return {k: json.dumps(v) for k, v in flat.items()}


def _before_of(algo) -> dict:
    """``{setting: value}`` that a run of ``algo`` written before each setting existed ran with."""
    if algo not in algorithm_names():
        return {}
    return values_before(get_algorithm(algo).Params())


def _variants(data: list[dict]) -> dict[str, str]:
    """A label per run: the settings in which its variant differs from the other runs of its
    (task, mismatch, algorithm); "" where all of them share one variant. A run from an earlier report
    brings the settings that report's ``runs.csv`` kept for it; from a report written before
    ``runs.csv`` had a settings column, only those its row label names, and in every other setting it
    counts as equal to the runs beside it."""
    by_algo: dict[tuple, list[dict]] = defaultdict(list)
    for d in data:
        m = d["metrics"]
        by_algo[(m["task"], m["mismatch"], m["algo"])].append(d)
    labels = {}
    for ds in by_algo.values():
        keys = sorted({k for d in ds for k in d["settings"]})
        differ = [k for k in keys if len({d["settings"][k] for d in ds if k in d["settings"]}) > 1
                  or any(k not in d["settings"] and not d.get("partial") for d in ds)]
        for d in ds:
            labels[d["folder"]] = ", ".join(f"{k}={d['settings'].get(k, '-')}" for k in differ)
    return labels


def row_label(row: dict) -> str:
    """The settings part of a ``runs.csv`` row's label: ``ppo.lr=0.0003, advisor-lr=0.001`` of the
    row ``ailo (ppo.lr=0.0003, advisor-lr=0.001)``; "" for a row that names none."""
    label = row["row"][len(row["algo"]):].strip()
    return label[1:-1] if label.startswith("(") else label


def label_settings(label: str) -> dict[str, str]:
    """The settings a report's row label names ("ppo.lr=0.0003, advisor-lr=0.001")."""
    return dict(part.partition("=")[::2] for part in re.split(r", (?=[\w.-]+=)", label) if "=" in part)


def _num(v) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(x) else x


def curve_series(rows: list[dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps, values)`` of column ``key`` over a curve's rows where it is set and not NaN."""
    xs, ys = [], []
    for r in rows:
        v = _num(r.get(key))
        if v is not None:
            xs.append(float(r["env_steps"]))
            ys.append(v)
    return np.array(xs), np.array(ys)


def evaluation_rows(rows: list[dict]) -> list[dict]:
    """The rows of a training curve that hold an evaluation (what a report keeps in ``curves/``)."""
    return [row for row in rows if _num(row.get("eval_return")) is not None]


def evaluation_csv(evals: list[dict]) -> str:
    """``evals`` as the CSV text of a report's ``curves/<run>.csv`` (every column any row has)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(dict.fromkeys(k for row in evals for k in row)), restval="")
    w.writeheader()
    w.writerows(evals)
    return buf.getvalue()


def _last(rows: list[dict], key: str, k: int = LAST_K) -> float | None:
    """Mean of the last ``k`` evaluations of a run (a less noisy read of where it ended)."""
    _, ys = curve_series(rows, key)
    return float(ys[-k:].mean()) if len(ys) else None


def stats(vals: list) -> tuple[float | None, float | None, int]:
    """Mean, sample std (ddof 1; None for one value) and count of the non-missing values."""
    v = [x for x in vals if x is not None]
    if not v:
        return None, None, 0
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else None), len(v)


def _fmt(vals: list, digits: int = 2) -> str:
    mean, std, n = stats(vals)
    if mean is None:
        return "-"
    f = f"{{:,.{digits}f}}"
    return f.format(mean) + (f" ± {f.format(std)}" if std is not None else "")


def _extra_names(metrics: dict) -> list[str]:
    """Policies besides the learner that a run evaluated (``final_<name>_normalized`` or ``_return``)."""
    names = []
    for k in metrics:
        if k.startswith("final_") and k.endswith("_return") and k != "final_eval_return":
            names.append(k[len("final_"):-len("_return")])
    return names


def _standing(m: dict) -> bool | None:
    """The run's "only survives" flag, recomputed from its final evaluation by the current rule."""
    if m.get("final_eval_forward") is None or m.get("final_eval_return") is None:
        return None
    try:
        max_steps = get_task(m["task"]).max_episode_steps
    except AiloError:
        max_steps = None
    return only_survives(m["final_eval_forward"], m["final_eval_return"], m.get("final_eval_length"), max_steps)


def _run_row(d: dict) -> dict:
    m, rows = d["metrics"], d["rows"]
    row = {"task": m["task"], "mismatch": m["mismatch"], "algo": m["algo"], "seed": m["seed"],
           **{col: m.get(key) for col, key in _FROM_RUNS_CSV.items()},
           "standing": _standing(m),
           f"last{LAST_K}_normalized": _last(rows, "eval_normalized"),
           f"last{LAST_K}_return": _last(rows, "eval_return"),
           "folder": d["folder"]}
    if not d.get("partial"):      # a run from a report without the column has none to keep
        row["settings"] = json.dumps(d["settings"], sort_keys=True)
    if d.get("versions"):
        row["versions"] = json.dumps(d["versions"], sort_keys=True)
    for name in _extra_names(m):
        row[f"{name}_normalized"] = m.get(f"final_{name}_normalized")
        row[f"{name}_return"] = m.get(f"final_{name}_return")
    return row


def report(runs: list[str | Path], out: str | Path, title: str = "ailo report", force: bool = False,
           videos: bool = False, expert: str | Path | None = None) -> dict:
    claim_folder(out, "report", force=force)
    runs = _expand([Path(r) for r in runs])
    if not runs:
        raise AiloError("no runs given: pass the --out folders of `ailo train`")
    unique = list(dict.fromkeys(r.resolve() for r in runs))          # one run passed twice is one run
    data = [d for r in unique for d in (_read_report(r) if _is_report(r) else [_read_run(r)])]
    labels = _variants(data)
    groups: dict[tuple, list[dict]] = defaultdict(list)
    base: dict[str, str] = {}   # row name ("ailo" or "ailo (<differing settings>)") -> algorithm
    for d in data:
        m = d["metrics"]
        name = m["algo"] + (f" ({labels[d['folder']]})" if labels[d["folder"]] else "")
        base[name] = m["algo"]
        key = (m["task"], m["mismatch"], name)
        if any(o["metrics"]["seed"] == m["seed"] for o in groups[key]):
            other = next(o["folder"] for o in groups[key] if o["metrics"]["seed"] == m["seed"])
            raise AiloError(f"{d['folder']} and {other} are the same setting and seed ({m['algo']}, seed "
                            f"{m['seed']}): pass one of them")
        groups[key].append(d)
    order = algorithm_names()
    settings = sorted({(t, mm) for t, mm, _ in groups})
    algos = sorted(base, key=lambda a: (order.index(base[a]) if base[a] in order else len(order), a))

    table_rows, run_rows = [], []
    for t, mm in settings:
        for a in algos:
            g = sorted(groups.get((t, mm, a), []), key=lambda d: d["metrics"]["seed"])
            if not g:
                continue
            rr = [_run_row(d) for d in g]
            for r in rr:
                r["row"] = a
            run_rows.extend(rr)
            extras = sorted({k[:-len("_normalized")] for r in rr for k in r
                             if k.endswith("_normalized") and k not in ("final_normalized", f"last{LAST_K}_normalized")})
            table_rows.append({"task": t, "mismatch": mm, "algo": a, "base_algo": base[a], "seeds": len(g),
                               "seed_list": [r["seed"] for r in rr], "env_steps": int(np.mean([r["env_steps"] or 0 for r in rr])),
                               "expert_return": rr[0]["expert_return"], "runs": rr, "extras": extras})

    md = [f"# {title}", "",
          "Normalized return = the learner's mean episodic return in the l-MDP / the expert's mean return in the e-MDP.",
          "`final` = 10 separate episodes with the mean action on evaluation seeds at the end of training;",
          f"`last {LAST_K}` = the mean of each run's last {LAST_K} evaluations (the final one included);",
          "`forward` = the forward-progress part of the return (Gymnasium's `reward_forward`, summed over an episode):",
          "standing still earns a locomotion task's healthy reward with no forward part;",
          "`only survives` = seeds that last at least half the time limit with a forward part under a tenth of their"
          " return. Cells: mean ± sample std",
          "(ddof 1) over the seeds. Runs that differ in more than the seed are separate rows, labelled with the",
          "settings that differ.", "", versions_line(data), "",
          "| task | mismatch | algo | seeds | env steps | expert return | final normalized | final return | "
          f"last {LAST_K} normalized | forward (final) | only survives | extra policies (final normalized) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    buf = io.StringIO()
    w = csv.writer(buf)
    header = ["task", "mismatch", "algo", "seeds", "env_steps", "expert_return",
              "final_normalized_mean", "final_normalized_std", "final_return_mean", "final_return_std",
              f"last{LAST_K}_normalized_mean", f"last{LAST_K}_normalized_std", "forward_mean", "forward_std",
              "only_survives", "extra_policies"]
    w.writerow(header)
    for r in table_rows:
        rr = r["runs"]
        col = {k: [x.get(k) for x in rr] for k in ("final_normalized", "final_return", f"last{LAST_K}_normalized",
                                                    "final_forward")}
        standing = [x["standing"] for x in rr if x["standing"] is not None]
        surv = f"{sum(standing)} of {len(standing)}" if standing else "-"
        extras = "; ".join(f"{e} {_fmt([x.get(e + '_normalized') for x in rr])}" for e in r["extras"])
        exp = f"{r['expert_return']:,.0f}" if r["expert_return"] else "-"
        # returns to the unit on the locomotion tasks; to 2 decimals where the expert's is small (the grid's is 1)
        digits = 2 if r["expert_return"] and abs(r["expert_return"]) < 100 else 0
        md.append(f"| {r['task']} | {r['mismatch']} | {r['algo']} | {r['seeds']} | {r['env_steps']:,} | {exp} | "
                  f"{_fmt(col['final_normalized'])} | {_fmt(col['final_return'], digits)} | "
                  f"{_fmt(col[f'last{LAST_K}_normalized'])} | {_fmt(col['final_forward'], 0)} | {surv} | {extras} |")
        cells = []
        for k in ("final_normalized", "final_return", f"last{LAST_K}_normalized", "final_forward"):
            mean, std, _ = stats(col[k])
            cells += ["" if mean is None else f"{mean:.10g}", "" if std is None else f"{std:.10g}"]
        w.writerow([r["task"], r["mismatch"], r["algo"], r["seeds"], r["env_steps"], r["expert_return"] or "", *cells,
                    sum(standing) if standing else "",
                    ";".join(f"{e}={stats([x.get(e + '_normalized') for x in rr])[0]}" for e in r["extras"])])

    run_keys = sorted({k for r in run_rows for k in r if k not in ("folder", "row")})
    run_buf = io.StringIO()
    rw = csv.DictWriter(run_buf, fieldnames=["row", *run_keys, "folder"], restval="")
    rw.writeheader()
    for r in run_rows:
        rw.writerow(r)

    figures = {}
    out = Path(out)
    with atomic_files(out) as tmp:
        write_owner(tmp, "report", ["report.md", "table.csv", "runs.csv", "summary.json", "curves",
                                    *[f"curves_{t}_{_slug(mm)}.png" for t, mm in settings],
                                    *([f"video_{t}_{_slug(mm)}.gif" for t, mm in settings] if videos else [])])
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        (tmp / "curves").mkdir()
        for t, mm in settings:
            fig, ax = plt.subplots(figsize=(6, 4))
            for i, a in enumerate(algos):
                colour = plt.get_cmap("tab10")(i % 10)   # one colour per algorithm; its extra policies dotted in it
                g = groups.get((t, mm, a))
                if not g:
                    continue
                extras = sorted({n for d in g for n in _extra_names(d["metrics"])})
                for key, style, label in [("eval_normalized", "-", a)] + [(f"{e}_normalized", ":", f"{a} {e}")
                                                                         for e in extras]:
                    curves = [curve_series(d["rows"], key) for d in g]
                    curves = [c for c in curves if len(c[0])]
                    if not curves:
                        continue
                    n = min(len(c[0]) for c in curves)
                    x = curves[0][0][:n]
                    ys = np.stack([c[1][:n] for c in curves])
                    ax.plot(x, ys.mean(0), style, color=colour, label=f"{label} ({len(curves)} seeds)")
                    if len(curves) > 1:
                        ax.fill_between(x, ys.min(0), ys.max(0), alpha=0.2 if style == "-" else 0.08, color=colour)
            ax.set_xlabel("env steps (l-MDP)")
            ax.set_ylabel("normalized return (evaluation)")
            ax.set_title(f"{t} ({mm})")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
            fig.tight_layout()
            name = f"curves_{t}_{_slug(mm)}.png"
            fig.savefig(tmp / name, dpi=110)
            plt.close(fig)
            figures[f"{t}/{mm}"] = name
        for r in run_rows:
            d = next(x for x in data if x["folder"] == r["folder"])
            (tmp / "curves" / curve_file(r)).write_text(evaluation_csv(evaluation_rows(d["rows"])))
        md += ["", *[f"![{k}]({v})" for k, v in figures.items()]]
        if videos:
            from ailo.stages.render import render

            for t, mm in settings:
                # a run from an earlier report has no policy here: only run folders are rendered
                own = {a: [d for d in groups.get((t, mm, a), []) if "label" not in d] for a in algos}
                cands = [a for a in algos if own[a]]
                if not cands:
                    continue
                pick = next((a for a in cands if base[a] == "ailo"), cands[0])
                run = min(own[pick], key=lambda d: d["metrics"]["seed"])
                name = f"video_{t}_{_slug(mm)}.gif"
                info = render(Path(run["folder"]) / "policy", tmp / name, expert=expert)
                md += ["", f"{t} ({mm}), {pick} seed {run['metrics']['seed']}: return {info['return']:.0f} in "
                           f"{info['steps']} steps" + (f"; beside it the expert in its e-MDP ({info['expert_return']:.0f})"
                                                        if expert else "") + ":", f"![video]({name})"]
        md += ["", "Per-run numbers: `runs.csv`; each run's evaluations: `curves/`."]
        (tmp / "report.md").write_text("\n".join(md) + "\n")
        (tmp / "table.csv").write_text(buf.getvalue())
        (tmp / "runs.csv").write_text(run_buf.getvalue())
        # in the table's order, which a report read back keeps (the order the runs were passed in would not be)
        summary = {"runs": [r["folder"] for r in run_rows], "rows": [{k: v for k, v in r.items() if k != "runs"}
                                                                  for r in table_rows],
                   "per_run": run_rows, "figures": figures}
        write_json(tmp / "summary.json", summary)
    return summary


def curve_file(run: dict) -> str:
    """The file name of a run's evaluations in a report's ``curves/``, from its ``runs.csv`` row
    (task, mismatch, row label, seed)."""
    return f"{_slug(run['task'] + '_' + run['mismatch'] + '_' + run['row'])}_s{run['seed']}.csv"


def report_curves(folder: str | Path) -> list[tuple[dict, Path]]:
    """Each ``runs.csv`` row of a report folder written by :func:`report`, with the path of its
    evaluation curve in ``curves/``: what a script reading committed results iterates over."""
    folder = Path(folder)
    out = []
    for r in read_report_csv(folder / "runs.csv"):
        _require(folder, r, ("row", "task", "mismatch", "seed"))
        out.append((r, folder / "curves" / curve_file(r)))
    return out


def _slug(text: str) -> str:
    keep = []
    for ch in text:
        keep.append(ch if ch.isalnum() or ch in "-_." else ("-" if ch == ":" else "_"))
    return "".join(keep).strip("_")
