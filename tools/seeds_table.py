#!/usr/bin/python3
"""The training-seed table of the Table 2 policies (docs/learned_results.md) from tools/seeds.sh's
output folder.

  /usr/bin/python3 tools/seeds_table.py runs/seeds

One row per finished run (policy, training seed: its utilization and items packed on the public
test file under zhao-area and pct-massflow; seed 1 is the committed checkpoint), then per policy
the mean and standard deviation over its training seeds under each rule.
"""
import glob
import json
import os
import statistics
import sys

RULES = ("zhao-area", "pct-massflow")


def run_row(folder):
    policy, seed = os.path.basename(folder).rsplit("-seed", 1)
    row = {"policy": policy, "seed": int(seed)}
    for rule in RULES:
        with open(os.path.join(folder, "test_%s.json" % rule)) as f:
            d = json.load(f)
        row[rule] = (100.0 * d["utilization"], d["num"])
    return row


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "runs/seeds"
    rows = [run_row(d) for d in sorted(glob.glob(os.path.join(out, "*-seed*")))
            if os.path.isdir(d) and os.path.exists(os.path.join(d, "done"))]
    print("| policy | training seed | zhao-area Uti / Num | pct-massflow Uti / Num |")
    print("|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["policy"], r["seed"])):
        cells = " | ".join("%.2f%% / %.1f" % r[rule] for rule in RULES)
        print("| %s | %d%s | %s |" % (r["policy"], r["seed"], " (committed)" if r["seed"] == 1 else "",
                                       cells))
    print()
    print("| policy | training seeds | zhao-area mean ± sd | pct-massflow mean ± sd |")
    print("|---|---|---|---|")
    groups = {}
    for r in rows:
        groups.setdefault(r["policy"], []).append(r)
    for policy, rs in sorted(groups.items()):
        cells = []
        for rule in RULES:
            v = [r[rule][0] for r in rs]
            sd = " ± %.2f" % statistics.stdev(v) if len(v) > 1 else ""
            cells.append("%.2f%%%s" % (statistics.mean(v), sd))
        print("| %s | %d | %s |" % (policy, len(rs), " | ".join(cells)))


if __name__ == "__main__":
    main()
