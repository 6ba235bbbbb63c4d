#!/usr/bin/env python3
"""Prints the markdown physics table from the cells tools/make_physics_table.sh wrote.

Usage: physics_table.py OUT_DIR SETTING... -- RULE...
For each setting and policy: one row per rule with the utilisation (eval), the share of standing
episodes, the share of moved boxes and the worst displacement; and, over the episodes that fell,
how the first box that moved was supported in the plan (share of its base on tops at its z, and
whether its centre lay over a supporting box); and the share standing under harsher physics
(friction 0.3, 3 cm release drop) when the script made that run.
"""
import csv
import glob
import json
import os
import sys


def support(boxes, i):
    """Share of box i's base resting on tops at its z, and whether its centre is over one."""
    x, y, z, l, w, h = boxes[i]
    if z == 0:
        return 1.0, True
    area, centre = 0, False
    cx2, cy2 = 2 * x + l, 2 * y + w
    for j in range(i):
        bx, by, bz, bl, bw, bh = boxes[j]
        if bz + bh != z:
            continue
        ox = max(0, min(x + l, bx + bl) - max(x, bx))
        oy = max(0, min(y + w, by + bw) - max(y, by))
        area += ox * oy
        if ox > 0 and oy > 0 and 2 * bx <= cx2 <= 2 * (bx + bl) and 2 * by <= cy2 <= 2 * (by + bw):
            centre = True
    return area / (l * w), centre


def read_placements(path):
    seqs = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            seqs.setdefault(int(row["seq"]), []).append(
                tuple(int(row[k]) for k in ("x", "y", "z", "l", "w", "h")))
    return seqs


def main():
    args = sys.argv[1:]
    out = args[0]
    sep = args.index("--")
    settings, rules = args[1:sep], args[sep + 1:]
    print("| setting | policy | rule | Uti (%) | episodes | stand (%) | boxes moved (%) | "
          "worst displacement (m) | first mover's support share (median, fallen episodes) | "
          "centre over a supporter (fallen) | first move at its own release | "
          "stand (%), harsh |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in settings:
        policies = sorted({os.path.basename(p).split("__")[1]
                           for p in glob.glob(os.path.join(out, s + "__*.physics.json"))},
                          key=lambda p: (p != "onlinebph", p))
        for p in policies:
            for r in rules:
                tag = os.path.join(out, f"{s}__{p}__{r}")
                if not os.path.exists(tag + ".physics.json"):
                    continue
                ev = json.load(open(tag + ".eval.json"))
                ph = json.load(open(tag + ".physics.json"))
                sm = ph["summary"]
                places = read_placements(tag + ".csv")
                shares, centre, own = [], 0, 0
                for e in ph["episodes"]:
                    if e["stands"]:
                        continue
                    share, c = support(places[e["seq"]], e["first_moved"])
                    shares.append(share)
                    centre += c
                    own += e["moved_during"] == e["first_moved"]
                fallen = len(shares)
                shares.sort()
                med = f"{shares[fallen // 2]:.2f}" if fallen else "—"
                harsh = "—"
                if os.path.exists(tag + ".harsh.json"):
                    hs = json.load(open(tag + ".harsh.json"))["summary"]
                    harsh = f"{100 * hs['standing_share']:.1f}"
                pol = "heuristic:onlinebph" if p == "onlinebph" else f"`models/{p}.h5`"
                print(f"| {s} | {pol} | {r} | {100 * ev['utilization']:.2f} | {sm['episodes']} | "
                      f"{100 * sm['standing_share']:.1f} | {100 * sm['moved_share']:.2f} | "
                      f"{sm['worst_displacement_m']:.3f} | {med} | "
                      f"{centre}/{fallen} | {own}/{fallen} | {harsh} |")


if __name__ == "__main__":
    main()
