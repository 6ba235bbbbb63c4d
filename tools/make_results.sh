#!/usr/bin/env bash
# Regenerates docs/results.md: the trained checkpoints models/<setting>.h5 and every heuristic on
# every named setting of the results table, through
# `packtree eval --json`, with the reference figures of ../shared/BENCHMARKS.md beside ours.
#
#   tools/make_results.sh                 # from the repository root, after building ./build
#   PACKTREE=./build-heur/tools/packtree tools/make_results.sh
#
# Fixed inputs (change them here, nowhere else):
#   generated settings: --seed 1, sequences 0..1999 (2,000 per cell);
#   Zhao et al. 2021 files: ../shared/data/zhao2021/{rs,cut1,cut2}.csv with --first 1 --count 2000
#     (the original evaluation skips sequence 0);
#   macs on seed-e1/e2: 30 sequences only, as the seed paper's N = 30 (70-300 ms per decision on a
#     100 x 100 grid).
# Every cell runs with capacity.max_ems=1024 (the default 256 overflows on pct-c2 and seed-e2).
set -euo pipefail

cd "$(dirname "$0")/.."
PACKTREE=${PACKTREE:-./build/tools/packtree}
OUT=${OUT:-docs/results.md}
DATA=../shared/data/zhao2021
SEED=1
COUNT=2000
MACS_SEED_E_COUNT=30
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
# KEEP_JSONL=FILE keeps the raw results; REUSE_JSONL=FILE only re-renders a previous run.
JSONL=${KEEP_JSONL:-$WORK/results.jsonl}

# The explanation of every gap over 3 points to a reference figure (written from a real run).
write_notes() {
  cat >"$1" <<'NOTES'
## Gaps to the reference figures (over 3 points)

Sampling error first: with Var about 10e-3 the standard error of a mean utilization is about
0.7 points over the reference's 200 sequences and 1.8 points over the seed paper's 30 runs, so
the gaps below are not noise. The zhao-*, pct-s3, pct-c1 and pct-c2 rows have no published
heuristic figure to compare with (BENCHMARKS.md lists learned methods only there).

**pct-s1 / pct-s2, dbl and hm (ours higher by 3-6 points): not explained yet.** The reference
code loops `lx in range(L - l)`, `ly in range(W - w)` with the unrotated item's size, which reads
as never trying the positions flush with the right and back walls. `--set fc_range=reference`
runs exactly that loop (docs/candidates.md), and it does not give the reference's figures: on the
same 2,000 sequences dbl falls to 47.2% / 55.8% (pct-s1 / pct-s2; reference 58.1% / 70.9%), hm to
41.8% / 50.9% (57.3% / 67.7%), and random, which uses the same loop in the reference, to 29.3% /
31.7%, while the reference's random (38.2% / 38.5%) matches our full range (38.2% / 41.4%). So
the reference's run did not restrict its grid the way its code reads, and the range is not the
cause. The stability rule and tie order are the same (pct-massflow on s1, none on s2; ties in
the reference's loop order); the cause is open. Checked: `packtree eval --setting pct-s1 --policy
heuristic:dbl --count 2000 --seed 1 --set capacity.max_ems=1024 --set scheme=fc --set
fc_range=reference` (and hm, random; pct-s2).

**pct-s1 / pct-s2, lsah and lsah-ref (higher by 2-11 points): the reference's episode end.**
The reference (PCT `LASH`) places the item only at each EMS's front-left corner and measures the
bounding box up to the new item's top instead of the pile's; `lsah` uses the 4 bottom corners and
the pile's box, as Hu et al. 2017 state the rule, and `lsah-ref` is the reference's rule. The rule
itself packs better (lsah-ref is above lsah), so the gap is elsewhere: the reference starts its
search at `bestScore = L W + W H + H L` with a strict `<`, so once the pile spans the floor it
never takes a placement that touches the ceiling (its box would be the whole bin), and like all
the PCT heuristic code it ends the episode as soon as its own rule finds nothing, instead of
falling back to the other candidates. `packtree eval --end-on-fallback` ends our episodes at the
same point (docs/heuristics.md). With it, on the same 2,000 sequences: lsah-ref 53.0% on pct-s1
and 65.0% on pct-s2 (reference 52.6% / 64.8%), onlinebph-first 51.9% / 59.7% (52.6% / 60.4%),
br 48.9% / 56.8% (48.4% / 57.7%), all within 1 point. Our EMS sets, feasibility test and tie order
therefore agree with the reference's: the table's default (fall back, end the episode only when
the scheme has no candidate) is what makes ours higher. Checked: `packtree eval --setting pct-s1
--policy heuristic:lsah-ref --count 2000 --seed 1 --set capacity.max_ems=1024 --end-on-fallback`
(and pct-s2; onlinebph-first, br).

**pct-s1 / pct-s2, macs (higher by 15-26 points).** The reference calls
`calc_maximal_usable_spaces(container, height)` with the candidate's landing height, so it sums the
empty rectangles of the levels below the item only: every floor placement scores 0 and high
placements win, the opposite of the rule. We sum all levels of the bin. The reference figure is
also from 10 episodes only. Scoring rule, not noise.

**Table 1 (seed-e1 / seed-e2 against the seed paper).** Run the PCT code's way, OnlineBPH and
LSAH are within 1.5 points of the paper in both experiments, and their item counts within 1, which
is what identifies the environment (PCT's discrete settings on a 100-unit grid). In the per-setting
tables below the same rules run with our fallback (the episode ends only when the scheme has no
candidate), which is why lsah-ref and onlinebph-first sit 10-14 points above the paper's figures
there: those `gap` cells compare different episode ends. Three rows differ by more than 2 points:
(1) **random** (PCT code 29.4% / 30.6%, paper 35.7% / 38.1%): open. The PCT code's random draws
from every grid position; on PCT's own 10-unit grid that gives 38.2% (pct-s1, matching the PCT
repository's figure), on the 100-unit grid the sliver-leaving positions are 100 times as many.
Drawn from a candidate scheme instead it is 42.7% / 44.8% (`scheme=ev`), 43.9% / 46.8% (`cp`) and
50.6% / 54.0% (EMS, the "ours" column), so no candidate set we have lands on the paper's figure;
which random the paper ran is not said. Drawn from every tenth grid position (`scheme=fc --set
fc_stride=10`) it is 38.2% / 15.4 items and 41.4% / 16.8 (exactly pct-s1's and pct-s2's random, as
it must be), so the paper's 35.7% / 14.9 and 38.1% / 15.7 lie between the unit grid and the
10-unit grid, 2.5 and 3.3 points below the latter. (2) **macs** (ours 67.2% / 73.9% on 30 sequences, paper
57.7% / 50.8%): the PCT code's MACS scores only the levels below the item's landing height (the
pct-s1 / pct-s2 paragraph above), which favours high placements and explains a lower figure,
most of all with 6 orientations; we keep the rule as stated and did not port that scoring. (3) the
learned **pct-s2.h5** on seed-e2 (86.8%, paper 78.1%): the same policy and figures as on pct-s2,
where it is above the published PCT (86.0%); the paper's own PCT row (77.8%) is 8 points below
PCT's published setting-2 figure, so the paper's learned runs were weaker than PCT's published
ones, not its environment harder. The checks: `packtree eval --setting seed-e1 --policy
heuristic:random --count 2000 --seed 1 --set capacity.max_ems=1024 --set scheme=ev` (and cp;
seed-e2).

**seed-c1 / seed-c2** (integer sides in [10, 50], mass-flow; named seed-e1 / seed-e2 until the
Table 1 environment was identified) have no published figures. Compared with the paper's Table 1,
as they were, our heuristics sat 2-11 points below it; that comparison is superseded by the one
above.

**Table 2 (the Zhao et al. files).** The committed zhao-cut2 / zhao-rs / zhao-cut1 policies
under zhao-area miss Zhao et al.'s figures by 1.5 / 1.6 / 4.6 points. Over three training seeds
(the `training seeds` column) the recipes miss them by 4.1 / 3.3 / 6.8 points on average: one
seed in three trains slowly (docs/learned_results.md, "Training seeds of the committed policies",
with probes showing that both the initial parameters and the rollouts enter). Part of the
remaining gap may be the leaves: on the path that rebuilds a cut, the EMS corners offer only 89%
of the pieces' cut positions (8.5% of cuts rebuildable from them), while Zhao et al. act on every
grid cell; training on every grid position (`scheme=fc`) showed no gain in 2 M-step probes on
CUT-1 and CUT-2 nor in a CUT-2 fine-tune. Open. Under pct-massflow, the rule the seed paper most
likely used, the pct-s1 / pct-s2 policies (trained on other items) are above every figure of the
seed paper's Table 2 (RS 72.8 / 81.3%, CUT-2 75.8 / 82.0% against 65.3 / 70.7% and 75.3 /
76.6%), and above the policies trained under zhao-area on these very items (by about three and
five sd of the trained recipes' seeds on CUT-2 / RS; the transferred policies are one run each;
our reading is that a policy trained under the strict rule keeps its caution under the lax one).
Under zhao-area the transferred pct-s1 policy is 7-13 points below the trained ones: it never
learned that rule.
NOTES
}

HEURISTICS="random dbl hm lsah lsah-ref onlinebph-first onlinebph macs br br-paper bestfit-ep bmf"
SETTINGS="pct-s1 pct-s2 pct-s3 pct-c1 pct-c2 zhao-rs zhao-cut1 zhao-cut2 zhao-rs-o1 zhao-cut1-o1 zhao-cut2-o1 zhao-rs-o6 zhao-cut1-o6 zhao-cut2-o6 seed-e1 seed-e2 seed-c1 seed-c2"
# The public Zhao et al. test file of a zhao-* setting (zhao-cut2-o6 -> cut2).
zhao_file() { local b=${1#zhao-}; echo "$DATA/${b%-o[16]}.csv"; }
# tagged TABLE ROW args...: one eval, its JSON line tagged {"table": TABLE, "row": ROW}.
tagged() {
  local table=$1 row=$2
  shift 2
  echo "== $table $row $*" >&2
  "$PACKTREE" eval "$@" --json 2>/dev/null | tail -1 |
    python3 -c 'import json,sys; r=json.loads(sys.stdin.read()); r["table"]=sys.argv[1]; r["row"]=sys.argv[2]; print(json.dumps(r))' \
      "$table" "$row" >>"$JSONL"
}

if [[ -n ${REUSE_JSONL:-} ]]; then
  JSONL=$REUSE_JSONL
else
: >"$JSONL"
start=$(date +%s)
for setting in $SETTINGS; do
  for h in $HEURISTICS; do
    args=(--setting "$setting" --policy "heuristic:$h" --json --set capacity.max_ems=1024)
    # The candidate scheme of each heuristic decides when the episode ends (docs/heuristics.md).
    case $h in
      random | dbl | hm) args+=(--set scheme=fc) ;;
      bestfit-ep) args+=(--set scheme=ep --set capacity.max_candidates=1000) ;;
    esac
    case $setting in
      zhao-*) args+=(--sequences "$(zhao_file "$setting")" --first 1 --count "$COUNT") ;;
      seed-*)
        if [[ $h == macs ]]; then args+=(--count "$MACS_SEED_E_COUNT" --seed "$SEED");
        else args+=(--count "$COUNT" --seed "$SEED"); fi
        ;;
      *) args+=(--count "$COUNT" --seed "$SEED") ;;
    esac
    if [[ $setting == pct-c* ]] && [[ $h == dbl || $h == hm || $h == macs ]]; then
      # Grid heuristics refuse continuous settings; record the refusal itself.
      msg=$("$PACKTREE" eval "${args[@]}" 2>&1 >/dev/null || true)
      python3 -c 'import json,sys; print(json.dumps({"setting":sys.argv[1],"policy":"heuristic:"+sys.argv[2],"refused":sys.argv[3]}))' \
        "$setting" "$h" "$msg" >>"$JSONL"
      continue
    fi
    echo "== $setting $h" >&2
    "$PACKTREE" eval "${args[@]}" | tail -1 >>"$JSONL"
  done
done
# Trained policies: models/<setting>.h5 for every named setting that has one (docs/learned_results.md).
for setting in $SETTINGS; do
  model=models/$setting.h5
  [[ -f $model ]] || continue
  echo "== $setting $model" >&2
  case $setting in
    zhao-*) src=(--sequences "$(zhao_file "$setting")" --first 1 --count "$COUNT") ;;
    *) src=(--count "$COUNT" --seed "$SEED") ;;
  esac
  "$PACKTREE" eval --setting "$setting" --policy "$model" "${src[@]}" --json | tail -1 >>"$JSONL"
done
# The seed paper's Table 1 (seed-e1 = Experiment 1, seed-e2 = Experiment 2): each heuristic the
# paper lists, as the PCT repository's code runs it (its rule, the episode ends when the rule
# finds nothing: --end-on-fallback; random draws grid positions) and as our rulebook runs it
# (the stated rule, falling back to the scheme's other candidates); and the learned policies.
for setting in seed-e1 seed-e2; do
  e=(--setting "$setting" --set capacity.max_ems=1024 --seed "$SEED")
  tagged table1 "random|pct" "${e[@]}" --policy heuristic:random --set scheme=fc --count "$COUNT"
  tagged table1 "random|ours" "${e[@]}" --policy heuristic:random --count "$COUNT"
  tagged table1 "onlinebph|pct" "${e[@]}" --policy heuristic:onlinebph-first --end-on-fallback --count "$COUNT"
  tagged table1 "onlinebph|ours" "${e[@]}" --policy heuristic:onlinebph --count "$COUNT"
  tagged table1 "lsah|pct" "${e[@]}" --policy heuristic:lsah-ref --end-on-fallback --count "$COUNT"
  tagged table1 "lsah|ours" "${e[@]}" --policy heuristic:lsah --count "$COUNT"
  tagged table1 "macs|ours" "${e[@]}" --policy heuristic:macs --count "$MACS_SEED_E_COUNT"
done
# seed-e1/e2 are pct-s1/s2 scaled by ten (the same sequences times ten), so the pct-s1/s2
# policies run unchanged; each beside its own setting, at its training cap of 50 (pct-s1) / 100.
tagged table1 "learned|pct-s1.h5" --setting seed-e1 --policy models/pct-s1.h5 --count "$COUNT" --seed "$SEED" --set capacity.max_candidates=50
tagged table1 "same|pct-s1.h5" --setting pct-s1 --policy models/pct-s1.h5 --count "$COUNT" --seed "$SEED" --set capacity.max_candidates=50
tagged table1 "learned|pct-s2.h5" --setting seed-e2 --policy models/pct-s2.h5 --count "$COUNT" --seed "$SEED"
tagged table1 "same|pct-s2.h5" --setting pct-s2 --policy models/pct-s2.h5 --count "$COUNT" --seed "$SEED"
for setting in seed-e1 seed-e2; do
  [[ -f models/$setting.h5 ]] && tagged table1 "learned|$setting.h5" --setting "$setting" --policy "models/$setting.h5" --count "$COUNT" --seed "$SEED"
done
# The seed paper's Table 2 (RS / CUT-2; Experiment 1 = 2 orientations, 2 = 6): our policies on the
# public test files, under Zhao et al.'s rule (the presets') and under pct-massflow (the PCT
# code's); pct-s1/s2 transferred beside them.
for setting in zhao-rs zhao-cut1 zhao-cut2 zhao-rs-o6 zhao-cut1-o6 zhao-cut2-o6; do
  f=(--sequences "$(zhao_file "$setting")" --first 1 --count "$COUNT")
  models=()
  [[ -f models/$setting.h5 ]] && models+=("models/$setting.h5")
  if [[ $setting == *-o6 ]]; then models+=(models/pct-s2.h5); else models+=(models/pct-s1.h5); fi
  for m in "${models[@]}"; do
    for rule in zhao-area pct-massflow; do
      tagged table2 "$setting|$m|$rule" --setting "$setting" --policy "$m" "${f[@]}" --set stability=$rule
    done
  done
done
wall=$(( $(date +%s) - start ))
# CPU seconds of all the evals (user + sys of the children): divided by 2, the wall time this takes
# on 2 otherwise idle cores.
times >"$WORK/times.txt"  # a builtin with a redirection runs in this shell, not a subshell
cpu=$(tail -1 "$WORK/times.txt" | python3 -c 'import re,sys; print(sum(int(m)*60+float(s) for m,s in re.findall(r"(\d+)m([\d.]+)s", sys.stdin.read())))')
echo "{\"wall_seconds\": $wall, \"cpu_seconds\": $cpu, \"load_average\": \"$(cut -d' ' -f1-3 /proc/loadavg)\"}" >>"$JSONL"
fi
write_notes "$WORK/notes.md"

# The spread over training seeds (tools/seeds.sh, written by tools/seeds_table.py --json).
SEEDS=${SEEDS:-docs/seeds.json}
python3 - "$JSONL" "$OUT" "$WORK/notes.md" "$COUNT" "$MACS_SEED_E_COUNT" "$SEEDS" <<'PY'
import json, sys, platform, os
jsonl, out, notes, count, macs_count, seeds_file = sys.argv[1:7]
# {policy: {test: {"n", "mean", "sd"}}}: the committed policies' training seeds, where measured.
seeds = json.load(open(seeds_file))["summary"] if os.path.exists(seeds_file) else {}
def spread(policy, test):
    s = seeds.get(policy, {}).get(test)
    if s is None or s["n"] < 2: return "one run"
    return f"{s['mean']:.2f} ± {s['sd']:.2f} ({s['n']})"
# The test of a committed policy's own row in the seeds file: its Table 1 environment (pct-s1 /
# pct-s2 scaled by ten, the same sequences) or the public file under the preset's zhao-area rule.
own_test = {"pct-s1": "seed-e1", "pct-s2": "seed-e2"}
rows = [json.loads(l) for l in open(jsonl) if l.strip()]
run = next(r for r in rows if "wall_seconds" in r and "setting" not in r)
wall = run["wall_seconds"]
rows = [r for r in rows if "setting" in r]
heur = "random dbl hm lsah lsah-ref onlinebph-first onlinebph macs br br-paper bestfit-ep bmf".split()
settings = ("pct-s1 pct-s2 pct-s3 pct-c1 pct-c2 zhao-rs zhao-cut1 zhao-cut2 zhao-rs-o1 "
            "zhao-cut1-o1 zhao-cut2-o1 zhao-rs-o6 zhao-cut1-o6 zhao-cut2-o6 seed-e1 seed-e2 "
            "seed-c1 seed-c2").split()
tables = [r for r in rows if "table" in r]
rows = [r for r in rows if "table" not in r]
learned = [r for r in rows if not r["policy"].startswith("heuristic:")]
rows = [r for r in rows if r["policy"].startswith("heuristic:")]
cell = {(r["setting"], r["policy"].split(":", 1)[1]): r for r in rows}
# Reference figures (../shared/BENCHMARKS.md): the PCT repository's heuristic code on pct-s1/s2,
# and the seed paper's Table 1 (Experiment 1 / 2) on seed-e1/e2.
ref = {
    ("pct-s2", "dbl"): 70.9, ("pct-s1", "dbl"): 58.1,
    ("pct-s2", "hm"): 67.7, ("pct-s1", "hm"): 57.3,
    ("pct-s2", "lsah"): 64.8, ("pct-s1", "lsah"): 52.6,
    ("pct-s2", "lsah-ref"): 64.8, ("pct-s1", "lsah-ref"): 52.6,
    ("pct-s2", "onlinebph-first"): 60.4, ("pct-s1", "onlinebph-first"): 52.6,
    ("pct-s2", "br"): 57.7, ("pct-s1", "br"): 48.4,
    ("pct-s2", "macs"): 51.2, ("pct-s1", "macs"): 52.8,
    ("pct-s2", "random"): 38.5, ("pct-s1", "random"): 38.2,
    ("seed-e1", "random"): 35.7, ("seed-e2", "random"): 38.1,
    ("seed-e1", "onlinebph"): 50.4, ("seed-e2", "onlinebph"): 60.2,
    ("seed-e1", "onlinebph-first"): 50.4, ("seed-e2", "onlinebph-first"): 60.2,
    ("seed-e1", "lsah"): 51.5, ("seed-e2", "lsah"): 64.5,
    ("seed-e1", "lsah-ref"): 51.5, ("seed-e2", "lsah-ref"): 64.5,
    ("seed-e1", "macs"): 57.7, ("seed-e2", "macs"): 50.8,
}
ref_num = {("seed-e1", "random"): 14.9, ("seed-e2", "random"): 15.7,
           ("seed-e1", "onlinebph"): 20.1, ("seed-e2", "onlinebph"): 24.4,
           ("seed-e1", "onlinebph-first"): 20.1, ("seed-e2", "onlinebph-first"): 24.4,
           ("seed-e1", "lsah"): 20.8, ("seed-e2", "lsah"): 25.6,
           ("seed-e1", "lsah-ref"): 20.8, ("seed-e2", "lsah-ref"): 25.6,
           ("seed-e1", "macs"): 22.6, ("seed-e2", "macs"): 20.1}
L = []
L.append("# Results: trained policies and heuristic baselines\n")
L.append("Generated by `tools/make_results.sh` (do not edit by hand; the gap notes live in the "
         "script). Every heuristic runs under the named setting's rules (stability rule, "
         "orientations, episode end at the first item the candidate scheme cannot place); "
         "definitions in [heuristics.md](heuristics.md), settings in [settings.md](settings.md).\n")
L.append("Regenerate (from the repository root, after `cmake --build build --target packtree`):\n")
L.append("```\ntools/make_results.sh\n```\n")
cpu = run.get("cpu_seconds")
L.append(f"Last run: {wall} s wall ({wall/60:.1f} min) on {os.cpu_count()} cores "
         f"(`packtree eval` uses all cores), {platform.machine()}"
         + (f"; {cpu:.0f} CPU seconds in the evals, i.e. {cpu/2/60:.1f} min of wall time on 2 "
            f"idle cores; load average at the end {run.get('load_average')} (the machine is "
            f"shared)" if cpu else "") + ".\n")
L.append(f"Sequences: {count} per cell. Generated settings use `--seed 1` (sequences 0..{int(count)-1}); "
         f"zhao-* use the public files `../shared/data/zhao2021/{{rs,cut1,cut2}}.csv` with "
         f"`--first 1 --count {count}` (the original evaluation skips sequence 0); *-o1 = 1 orientation. "
         f"macs on seed-e1/e2 runs {macs_count} sequences only (marked *). "
         "Schemes: random, dbl, hm with `scheme=fc` (the episode ends when no grid position is "
         "feasible, matching their search space); bestfit-ep with `scheme=ep` and "
         "`capacity.max_candidates=1000` (no interception); the others with the default EMS "
         "scheme. All cells use `capacity.max_ems=1024`.\n")
L.append("Columns: Uti = mean utilization (%), Var = variance of the utilization x 1e-3, "
         "Num = mean items packed, ms = decision time per item in ms (policy + candidate "
         "generation of the environment, per thread), ref = reference utilization (%) where one "
         "exists: the PCT repository's heuristic code on 200 sequences (pct-s1, pct-s2; "
         "BENCHMARKS.md) or the seed paper's Table 1 (seed-e1, seed-e2; 30 runs).\n")
# The best published figures of trained policies (BENCHMARKS.md): PCT on pct-s1/s2/s3, the seed
# paper on seed-e1/e2.
published = {"pct-s1": 76.0, "pct-s2": 86.0, "pct-s3": 75.7, "seed-e1": 75.3, "seed-e2": 78.1,
             "zhao-rs": 62.1, "zhao-cut1": 76.2, "zhao-cut2": 70.2}
L.append("\n## Trained policies\n")
L.append("The committed checkpoints `models/<setting>.h5`, evaluated like the heuristics (greedy, "
         f"{count} sequences, `--seed 1`, the setting's default cap of 100 candidates); `published` is the "
         "best published figure (PCT on pct-s*, the seed paper on seed-e*, Zhao et al. 2021 under its own "
         "zhao-area rule on zhao-*; zhao-* policies run on the public test files). The training commands "
         "and wall times are in [learned_results.md](learned_results.md). `seeds` = mean ± sd of the "
         "same test over (n) training seeds of the committed recipe at the committed run's step "
         f"count (seed 1 = the committed checkpoint; `tools/seeds.sh`, [{seeds_file}]({os.path.relpath(seeds_file, os.path.dirname(out) or '.')})); "
         "`one run` where only the committed run exists. A gap to `published` within 2 sd of the "
         "seeds (where unmeasured: within 0.8 points, from the 10-minute pct-s1 main job's 0.18 sd "
         "over three seeds) is a tie.\n")
L.append("| setting | policy | Uti | Var | Num | ms | seeds | published | gap |")
L.append("|---|---|---|---|---|---|---|---|---|")
for r in sorted(learned, key=lambda r: settings.index(r["setting"])):
    u = 100 * r["utilization"]
    pub = published.get(r["setting"])
    L.append(f"| {r['setting']} | `{r['policy']}` | {u:.2f} | {r['variance_x1e3']:.2f} | "
             f"{r['num']:.1f} | {r['ms_per_item']:.3f} | "
             + spread(r["setting"], own_test.get(r["setting"], "zhao-area")) + " | "
             + ("—" if pub is None else f"{pub:.1f}") + " | "
             + ("" if pub is None else f"{u - pub:+.2f}") + " |")
missing = [s for s in published if s not in {r["setting"] for r in learned}]
if missing:
    L.append(f"\nNo trained checkpoint yet for: {', '.join(missing)}"
             + (" (seed-e1 / seed-e2 are pct-s1 / pct-s2 scaled by ten: the pct-s1 / pct-s2 policies "
                "are their Table 1 rows below)" if "seed-e1" in missing else "") + ".")
# The seed paper's Table 1 and Table 2, side by side with ours.
t1 = {(r["setting"], r["row"]): r for r in tables if r["table"] == "table1"}
def fig(r):
    if r is None: return "— | —"
    star = "*" if r["episodes"] != int(count) else ""
    return f"{100 * r['utilization']:.1f}{star} | {r['num']:.1f}"
L.append("\n## The seed paper's Table 1 (seed-e1 = Experiment 1, seed-e2 = Experiment 2)\n")
L.append("seed-e1 / seed-e2 are PCT's discrete settings 1 / 2 on a 100-unit grid (docs/settings.md). "
         "Each heuristic the paper lists runs two ways: **PCT code**, the PCT repository's version "
         "of the rule (onlinebph-first, lsah-ref; random over grid positions, `scheme=fc`), ending "
         "the episode when its own rule finds nothing (`--end-on-fallback`), which the paper says "
         "it used; **ours**, the rule as its paper states it (onlinebph, lsah, macs; random over the "
         "EMS candidates), falling back to the scheme's other candidates. The PCT code's MACS "
         "scores only the levels below the item (see the gap notes) and is not ported, so macs "
         "has our rule only. "
         f"{count} sequences (`--seed 1`; macs {macs_count}, marked *), `capacity.max_ems=1024`. "
         "The paper's figures are its Table 1 (N = 30). Uti in %, Num = items packed.\n")
L.append("| method | paper Exp. 1 Uti / Num | PCT code Uti | Num | ours Uti | Num | paper Exp. 2 Uti / Num | PCT code Uti | Num | ours Uti | Num |")
L.append("|---|---|---|---|---|---|---|---|---|---|---|")
paper1 = {"random": ("35.7", "14.9", "38.1", "15.7"), "onlinebph": ("50.4", "20.1", "60.2", "24.4"),
          "lsah": ("51.5", "20.8", "64.5", "25.6"), "macs": ("57.7", "22.6", "50.8", "20.1")}
for h, (u1, n1, u2, n2) in paper1.items():
    L.append(f"| {h} | {u1} / {n1} | " + fig(t1.get(("seed-e1", h + "|pct"))) + " | "
             + fig(t1.get(("seed-e1", h + "|ours"))) + f" | {u2} / {n2} | "
             + fig(t1.get(("seed-e2", h + "|pct"))) + " | " + fig(t1.get(("seed-e2", h + "|ours"))) + " |")
L.append("\nLearned (greedy, the same sequences; the paper's learned rows are from its Table 1):\n")
L.append("| method | Exp. 1 Uti | Num | Exp. 2 Uti | Num | training seeds (Exp. 1 / Exp. 2) |")
L.append("|---|---|---|---|---|---|")
for name, u1, n1, u2, n2 in [("Zhao et al. (paper)", 49.1, 19.6, 56.5, 22.6), ("PCT (paper)", 70.8, 27.5, 77.8, 29.6),
                             ("Xiong et al. (paper)", 72.6, 28.3, 75.6, 28.9), ("Ours (paper)", 75.3, 28.8, 78.1, 30.1)]:
    L.append(f"| {name} | {u1} | {n1} | {u2} | {n2} | |")
for label, k1, k2, sp in [("packtree pct-s1.h5 / pct-s2.h5 (trained on pct-s1 / pct-s2)", "learned|pct-s1.h5", "learned|pct-s2.h5",
                           spread("pct-s1", "seed-e1") + " / " + spread("pct-s2", "seed-e2")),
                          ("the same policies on pct-s1 / pct-s2 (same sequences / 10)", "same|pct-s1.h5", "same|pct-s2.h5", ""),
                          ("packtree seed-e1.h5 / seed-e2.h5", "learned|seed-e1.h5", "learned|seed-e2.h5", "")]:
    a, b = t1.get(("seed-e1", k1)) or t1.get(("pct-s1", k1)), t1.get(("seed-e2", k2)) or t1.get(("pct-s2", k2))
    if a is None and b is None: continue
    L.append(f"| {label} | " + fig(a) + " | " + fig(b) + f" | {sp} |")
t2 = [r for r in tables if r["table"] == "table2"]
if t2:
    L.append("\n## The seed paper's Table 2 (RS / CUT-2) and Zhao et al. 2021\n")
    L.append("Our policies on the public Zhao et al. test files (`--first 1 --count "
             f"{count}`), each under Zhao et al.'s rule (`zhao-area`, the presets') and under the PCT "
             "code's `pct-massflow` (which the seed paper most likely ran; `--set stability=...`). "
             "Experiment 1 = 2 orientations, Experiment 2 = 6 (the `-o6` presets). Paper figures: "
             "the seed paper's full method (Exp. 1 RS 65.3 / CUT-2 75.3, Exp. 2 70.7 / 76.6) and "
             "Zhao et al. 2021 with 2 orientations under zhao-area (RS 62.1, CUT-1 76.2, CUT-2 70.2). "
             "The training commands are in learned_results.md.\n")
    paper2 = {"zhao-rs": "65.3 (seed) / 62.1 (Zhao)", "zhao-cut1": "— / 76.2 (Zhao)",
              "zhao-cut2": "75.3 (seed) / 70.2 (Zhao)", "zhao-rs-o6": "70.7 (seed)",
              "zhao-cut1-o6": "—", "zhao-cut2-o6": "76.6 (seed)"}
    L.append("| test file (setting) | policy | zhao-area Uti | Num | pct-massflow Uti | Num | "
             "training seeds: zhao-area / pct-massflow | paper |")
    L.append("|---|---|---|---|---|---|---|---|")
    seen = []
    for r in t2:
        st, m, rule = r["row"].split("|")
        if (st, m) not in seen: seen.append((st, m))
    by = {tuple(r["row"].split("|")): r for r in t2}
    for st, m in seen:
        sp = (spread(st, "zhao-area") + " / " + spread(st, "pct-massflow")
              if m == f"models/{st}.h5" else "transferred")
        L.append(f"| {st} | `{m}` | " + fig(by.get((st, m, "zhao-area"))) + " | "
                 + fig(by.get((st, m, "pct-massflow"))) + f" | {sp} | {paper2.get(st, '—')} |")
L.append("\n# Heuristic baselines")
for s in settings:
    L.append(f"\n## {s}\n")
    L.append("| heuristic | Uti | Var | Num | ms | ref | gap |")
    L.append("|---|---|---|---|---|---|---|")
    for h in heur:
        r = cell.get((s, h))
        if r is None:
            L.append(f"| {h} | — | — | — | — | — | not run |")
            continue
        if "refused" in r:
            L.append(f"| {h} | — | — | — | — | — | refused: grid heuristic on a continuous bin |")
            continue
        u = 100 * r["utilization"]
        star = "*" if r["episodes"] != int(count) else ""
        rf = ref.get((s, h))
        rn = ref_num.get((s, h))
        rtxt = "—" if rf is None else (f"{rf:.1f}" + (f" / {rn} items" if rn else ""))
        gap = "" if rf is None else f"{u - rf:+.1f}"
        L.append(f"| {h}{star} | {u:.1f} | {r['variance_x1e3']:.2f} | {r['num']:.1f} | "
                 f"{r['ms_per_item']:.3f} | {rtxt} | {gap} |")
L.append("")
L.append(open(notes).read())
tmp = out + ".tmp"
open(tmp, "w").write("\n".join(L) + "\n")
os.replace(tmp, out)
PY
echo "wrote $OUT" >&2
