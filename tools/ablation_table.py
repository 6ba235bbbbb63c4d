#!/usr/bin/python3
"""The diffusion ablation table of docs/learned_results.md from tools/ablation.sh's output folder.

  /usr/bin/python3 tools/ablation_table.py runs/ablation

One row per finished run (arm, setting, training seed: its test utilization on 2,000 sequences of
test seeds 1 and 2, steps, wall minutes, the share of decisions that picked a proposal over its
last 10% of updates), then per arm and setting the mean over training seeds of the two-test-seed
mean, with the spread (max - min) over training seeds.
"""
import csv
import glob
import json
import os
import statistics
import sys

ARMS = {"full": "(1) SW-GAN + diffusion", "plain": "(2) w/o SW-GAN", "ems": "(3) w/o both (EMS only)",
        "dfonly": "(4) diffusion only", "full0.5": "(1) with the first gate (diffusion_join 0.5)",
        "taken": "(1) with diffusion_target=taken", "joint": "(1) with diffusion_condition=joint"}


def run_row(folder):
    name = os.path.basename(folder)
    arm, rest = name.split("-", 1)
    setting, seed = rest.rsplit("-seed", 1)
    tests = []
    for s in (1, 2):
        path = os.path.join(folder, "test_seed%d.json" % s)
        with open(path) as f:
            tests.append(100.0 * json.load(f)["utilization"])
    with open(os.path.join(folder, "train_log.csv")) as f:
        rows = list(csv.DictReader(f))
    last = rows[-1]
    tail = rows[-max(1, len(rows) // 10):]
    picked = sum(float(r.get("proposal_picked", 0) or 0) for r in tail) / len(tail)
    return {"arm": arm, "setting": setting, "seed": int(seed), "t1": tests[0], "t2": tests[1],
            "steps": int(last["env_steps"]), "minutes": float(last["wall_s"]) / 60.0,
            "picked": 100.0 * picked}


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "runs/ablation"
    rows = [run_row(d) for d in sorted(glob.glob(os.path.join(out, "*-seed*")))
            if os.path.isdir(d) and os.path.exists(os.path.join(d, "done"))]
    print("| arm | setting | training seed | test seed 1 | test seed 2 | steps | wall min | picked a proposal |")
    print("|---|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["setting"], r["arm"], r["seed"])):
        print("| %s | %s | %d | %.2f%% | %.2f%% | %.1f M | %.1f | %.1f%% |" % (
            ARMS.get(r["arm"], r["arm"]), r["setting"], r["seed"], r["t1"], r["t2"],
            r["steps"] / 1e6, r["minutes"], r["picked"]))
    print()
    print("| arm | setting | training seeds | mean | sd over training seeds | spread (max - min) |")
    print("|---|---|---|---|---|---|")
    groups = {}
    for r in rows:
        groups.setdefault((r["setting"], r["arm"]), []).append((r["t1"] + r["t2"]) / 2)
    for (setting, arm), v in sorted(groups.items()):
        sd = "%.2f" % statistics.stdev(v) if len(v) > 1 else "-"
        print("| %s | %s | %d | %.2f%% | %s | %.2f |" % (ARMS.get(arm, arm), setting, len(v),
                                                      sum(v) / len(v), sd, max(v) - min(v)))


if __name__ == "__main__":
    main()
