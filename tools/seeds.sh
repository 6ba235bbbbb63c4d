#!/usr/bin/env bash
# Training seeds of the committed policies (docs/learned_results.md, "Training seeds of the
# committed policies"): each run repeats a committed policy's recipe (its models/*.json) with
# another seed, for the step count the committed run reached, one run after another and
# resumable (tools/queue_lib.sh). Seed 1 is the committed checkpoint itself (models/POLICY.h5,
# evaluated only). Tests (DIR/test_NAME.json):
#   zhao-*: the public Zhao et al. file (`--first 1 --count 2000`) under zhao-area and under
#     pct-massflow (test_zhao-area.json, test_pct-massflow.json);
#   pct-s1 / pct-s2: the seed paper's Table 1 environment seed-e1 / seed-e2 (pct-s1 / pct-s2
#     scaled by ten), 2,000 sequences of test seeds 1 and 2 (test_seed-e1.json,
#     test_seed-e1-t2.json; pct-s1 at its training cap of 50 candidates, as docs/results.md).
#   tools/seeds.sh BIN OUT RUN...      RUN = policy:seed, policy one of
#     zhao-cut2 zhao-rs zhao-cut1 zhao-cut2-o6 zhao-rs-o6 pct-s1 pct-s2
#   /usr/bin/python3 tools/seeds_table.py OUT     the table
set -uo pipefail
bin=$1 QUEUE_OUT=$2; shift 2
here=$(cd "$(dirname "$0")" && pwd)
source "$here/queue_lib.sh"
root=$here/..
mkdir -p "$QUEUE_OUT"
# test_policy DIR NAME EVAL-ARGS...: one test of a run's policy, DIR/test_NAME.json.
test_policy() {
  local dir=$1 name=$2; shift 2
  nice -n 5 "$bin" eval "$@" --json > "$dir/test_$name.json" 2> "$dir/eval_$name.err" ||
    { queue_log "FAILED eval $dir $name (see $dir/eval_$name.err)"; rm -f "$dir/test_$name.json"; tests_ok=0; }
}
for run in "$@"; do
  IFS=: read -r policy seed <<< "$run"
  case $policy in
    zhao-cut2) cfg=zhao-cut2-45min steps=17700000 ;;
    zhao-rs) cfg=zhao-rs-30min steps=14500000 ;;
    zhao-cut1) cfg=zhao-cut1 steps=15000000 ;;
    zhao-cut2-o6) cfg=zhao-cut2-o6 steps=15000000 ;;
    zhao-rs-o6) cfg=zhao-rs-o6 steps=12000000 ;;
    pct-s1) cfg=pct-s1-2h steps=38100000 ;;
    pct-s2) cfg=pct-s2-2h steps=21500000 ;;
    *) echo "seeds.sh: unknown policy '$policy' in '$run' (zhao-cut2, zhao-rs, zhao-cut1, zhao-cut2-o6, zhao-rs-o6, pct-s1, pct-s2)" >&2; exit 2 ;;
  esac
  name=$policy-seed$seed dir=$QUEUE_OUT/$policy-seed$seed
  if [ "$seed" = 1 ]; then
    [ -f "$dir/done" ] && continue
    mkdir -p "$dir"; best=$root/models/$policy.h5; queue_log "evaluate the committed $best"
  else
    queue_train "$name" "$steps" "$bin" --config "$root/models/$cfg.json" --set seed="$seed" || continue
    best=$dir/checkpoint_best.h5
  fi
  tests_ok=1
  case $policy in
    zhao-*)
      file=${policy#zhao-}; file=${file%-o6}
      for rule in zhao-area pct-massflow; do
        test_policy "$dir" "$rule" --setting "$policy" --policy "$best" --set stability=$rule \
          --sequences "$root/../shared/data/zhao2021/$file.csv" --first 1 --count 2000
      done ;;
    pct-s*)
      env=seed-e${policy#pct-s} cap=()
      [ "$policy" = pct-s1 ] && cap=(--set capacity.max_candidates=50)
      test_policy "$dir" "$env" --setting "$env" --policy "$best" --count 2000 --seed 1 "${cap[@]}"
      test_policy "$dir" "$env-t2" --setting "$env" --policy "$best" --count 2000 --seed 2 "${cap[@]}" ;;
  esac
  # A run whose test failed stays unfinished: the next queue run repeats its tests (its training
  # has reached the budget, so the resume ends at once).
  [ "$tests_ok" = 1 ] && queue_done "$name" "$steps"
done
