"""The reading of BCO's bc-lr 1e-4 on the reporting seeds (rules in ../COMMAND.md).

python results/hopper_bco_screen/reporting/read.py <candidate runs.csv>
The default arm is the headline grid's BCO rows (results/hopper_advisor_temp/grid/runs.csv).
"""
import csv
import statistics as st
import sys

DEFAULT = "results/hopper_advisor_temp/grid/runs.csv"


def bco_rows(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["algo"] == "bco"]
    return {(r["mismatch"].split(":")[0], int(r["seed"])): r for r in rows}


def mean_std(values):
    return st.mean(values), st.stdev(values)


def main(candidate_path):
    base, cand = bco_rows(DEFAULT), bco_rows(candidate_path)
    if sorted(base) != sorted(cand):
        sys.exit(f"runs differ: default {sorted(base)} candidate {sorted(cand)}")
    keys = sorted(cand)
    print("mismatch seed | default final last5 length forward | candidate final last5 length forward")
    for k in keys:
        b, c = base[k], cand[k]
        cols = ("final_normalized", "last5_normalized", "final_length", "final_forward")
        print(k[0], k[1], "|", *(f"{float(b[x]):.4f}" for x in cols), "|", *(f"{float(c[x]):.4f}" for x in cols))
    out = {}
    for name, arm in (("default", base), ("candidate", cand)):
        out[name] = {
            "final": mean_std([float(arm[k]["final_normalized"]) for k in keys]),
            "last5": mean_std([float(arm[k]["last5_normalized"]) for k in keys]),
        }
        f, l5 = out[name]["final"], out[name]["last5"]
        print(f"{name} (n={len(keys)}): final {f[0]:.4f} ± {f[1]:.4f}, last-5 {l5[0]:.4f} ± {l5[1]:.4f}")
    d, c = out["default"], out["candidate"]
    rule1 = (c["final"][0] - d["final"][0] > max(c["final"][1], d["final"][1])
             and c["last5"][0] > d["last5"][0])
    print("rule 1 (pooled lead):", rule1)
    rule2 = True
    for m in sorted({k[0] for k in keys}):
        mk = [k for k in keys if k[0] == m]
        bm = mean_std([float(base[k]["final_normalized"]) for k in mk])
        cm = mean_std([float(cand[k]["final_normalized"]) for k in mk])
        worse = bm[0] - cm[0] > max(bm[1], cm[1])
        rule2 = rule2 and not worse
        print(f"rule 2 {m}: default {bm[0]:.4f} ± {bm[1]:.4f}, candidate {cm[0]:.4f} ± {cm[1]:.4f}, worse: {worse}")
    print("adopt bc-lr 1e-4:", rule1 and rule2)


if __name__ == "__main__":
    main(sys.argv[1])
