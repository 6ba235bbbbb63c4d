#!/usr/bin/python3
"""The training-seed table of the committed policies (docs/learned_results.md, "Training seeds of
the committed policies") from tools/seeds.sh's output folder.

  /usr/bin/python3 tools/seeds_table.py runs/seeds                        # markdown tables
  /usr/bin/python3 tools/seeds_table.py runs/seeds --json docs/seeds.json  # and the file that
                                                                          # tools/make_results.sh reads

One row per finished run (policy, training seed: its utilization and items packed on each of its
tests, DIR/test_NAME.json; the training steps and wall time from DIR/train_log.csv; seed 1 is the
committed checkpoint, evaluated only), then per policy and test the mean and standard deviation
over the training seeds.
"""
import argparse
import csv
import glob
import json
import os
import statistics
import sys


def run_row(folder):
    policy, seed = os.path.basename(folder).rsplit("-seed", 1)
    row = {"policy": policy, "seed": int(seed), "tests": {}}
    for path in sorted(glob.glob(os.path.join(folder, "test_*.json"))):
        with open(path) as f:
            d = json.load(f)
        name = os.path.basename(path)[len("test_"):-len(".json")]
        row["tests"][name] = {"utilization": 100.0 * d["utilization"], "num": d["num"]}
    log = os.path.join(folder, "train_log.csv")
    if os.path.exists(log):
        with open(log) as f:
            last = list(csv.DictReader(f))[-1]
        row["env_steps"] = int(last["env_steps"])
        row["wall_seconds"] = float(last["wall_s"])
        row["best_validation"] = 100.0 * float(last["best_val_uti"])
    return row


def summarize(rows):
    """{policy: {test: (n, mean, sd or None)}} over the training seeds."""
    groups = {}
    for r in rows:
        for test, t in r["tests"].items():
            groups.setdefault(r["policy"], {}).setdefault(test, []).append(t["utilization"])
    return {p: {t: (len(v), statistics.mean(v), statistics.stdev(v) if len(v) > 1 else None)
                for t, v in tests.items()} for p, tests in groups.items()}


def main():
    parser = argparse.ArgumentParser(description="The training-seed table of tools/seeds.sh's runs.")
    parser.add_argument("out", nargs="?", default="runs/seeds", help="tools/seeds.sh's OUT folder")
    parser.add_argument("--json", dest="json_out", metavar="FILE",
                        help="also write the runs and the summary (read by tools/make_results.sh)")
    args = parser.parse_args()
    out, json_out = args.out, args.json_out
    if not os.path.isdir(out):
        sys.exit("seeds_table.py: %s: no such folder (tools/seeds.sh's OUT)" % out)
    rows = [run_row(d) for d in sorted(glob.glob(os.path.join(out, "*-seed*")))
            if os.path.isdir(d) and os.path.exists(os.path.join(d, "done"))]
    rows.sort(key=lambda r: (r["policy"], r["seed"]))
    print("| policy | training seed | test | Uti / Num | steps | wall | best validation |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        train = ("%.1f M | %.1f min | %.2f%%" % (r["env_steps"] / 1e6, r["wall_seconds"] / 60,
                                                r["best_validation"])
                 if "env_steps" in r else "committed | see above | see above")
        for test, t in sorted(r["tests"].items()):
            print("| %s | %d | %s | %.2f%% / %.1f | %s |" % (r["policy"], r["seed"], test,
                                                            t["utilization"], t["num"], train))
    print()
    print("| policy | test | training seeds | mean ± sd |")
    print("|---|---|---|---|")
    summary = summarize(rows)
    for policy, tests in sorted(summary.items()):
        for test, (n, mean, sd) in sorted(tests.items()):
            print("| %s | %s | %d | %.2f%%%s |" % (policy, test, n, mean,
                                                  "" if sd is None else " ± %.2f" % sd))
    if json_out:
        commit = os.path.join(out, "binary_commit")
        doc = {"source": "tools/seeds.sh " + out + " (tools/seeds_table.py)",
               "binary_commit": open(commit).read().strip() if os.path.exists(commit) else None,
               "runs": rows,
               "summary": {p: {t: {"n": n, "mean": m, "sd": sd} for t, (n, m, sd) in tests.items()}
                           for p, tests in summary.items()}}
        tmp = json_out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1, sort_keys=True)
            f.write("\n")
        os.replace(tmp, json_out)


if __name__ == "__main__":
    main()
