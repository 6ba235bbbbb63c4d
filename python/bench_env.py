#!/usr/bin/python3
"""Python-driven stepping against `packtree bench env`, side by side (docs/python.md).

Both step an EnvBatch of the same setting, batch size and thread count with a uniform random
choice among each slot's candidates (the CLI: rollout::RandomBatchPolicy in C++; here: NumPy),
after the same 40 warm-up steps, for the same number of seconds, and write the observations.
The runs alternate (C++, Python, C++, Python, ...) so that both see the same machine load.

  PYTHONPATH=build/python /usr/bin/python3 python/bench_env.py --packtree build/tools/packtree
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

# The script's folder holds packtree's sources, not the built package: import from PYTHONPATH.
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(
    os.path.abspath(__file__))]
import packtree  # noqa: E402


def bench_python(setting, batch, threads, seconds):
    env = packtree.EnvBatch(packtree.Setting(setting), batch, 1, threads)
    observation = env.reset()
    rng = np.random.default_rng(7)

    def act(observation):
        counts = packtree.num_candidates(observation)
        return (rng.random(batch) * counts).astype(np.int32)

    for _ in range(40):  # warm up as `packtree bench env` does
        observation, _, _, _ = env.step(act(observation))
    steps, utilization = 0, []
    t0 = time.perf_counter()
    elapsed = 0.0
    while elapsed < seconds:
        observation, _, _, finished = env.step(act(observation))
        utilization.extend(finished["utilization"])
        steps += batch
        elapsed = time.perf_counter() - t0
    env.close()
    return {"steps_per_s": steps / elapsed, "steps": steps, "seconds": elapsed,
            "episodes_finished": len(utilization),
            "mean_utilization": float(np.mean(utilization)) if utilization else 0.0}


def bench_cli(packtree_cli, setting, batch, threads, seconds):
    out = subprocess.run([packtree_cli, "bench", "env", "--setting", setting, "--batch",
                          str(batch), "--threads", str(threads), "--seconds", str(seconds),
                          "--json"], check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packtree", default=os.path.join(here, "..", "build", "tools", "packtree"),
                        help="the packtree command line (default: build/tools/packtree)")
    parser.add_argument("--setting", default="pct-s2")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    a = parser.parse_args()
    if not os.path.exists(a.packtree):
        sys.exit("bench_env.py: no packtree command line at %s (--packtree)" % a.packtree)
    cpp, py = [], []
    for _ in range(a.repeats):
        cpp.append(bench_cli(a.packtree, a.setting, a.batch, a.threads, a.seconds)["steps_per_s"])
        py.append(bench_python(a.setting, a.batch, a.threads, a.seconds)["steps_per_s"])
    result = {"setting": a.setting, "batch": a.batch, "threads": a.threads,
              "seconds": a.seconds, "repeats": a.repeats,
              "cpp_steps_per_s": cpp, "python_steps_per_s": py,
              "cpp_median": float(np.median(cpp)), "python_median": float(np.median(py)),
              "ratio": float(np.median(py) / np.median(cpp))}
    if a.json:
        print(json.dumps(result))
    else:
        print("%-8s %6s %7s %16s %16s %7s" % ("setting", "batch", "threads", "C++ steps/s",
                                             "Python steps/s", "ratio"))
        print("%-8s %6d %7d %16.0f %16.0f %6.1f%%" % (a.setting, a.batch, a.threads,
                                                    result["cpp_median"], result["python_median"],
                                                    100 * result["ratio"]))
        print("(medians of %d alternating runs of %.1f s; C++ %s, Python %s)" %
              (a.repeats, a.seconds, ", ".join("%.0f" % v for v in cpp),
               ", ".join("%.0f" % v for v in py)))


if __name__ == "__main__":
    main()
