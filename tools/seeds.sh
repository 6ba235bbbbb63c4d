#!/usr/bin/env bash
# Training seeds of the committed Table 2 policies (docs/learned_results.md, "Training seeds of the
# Table 2 policies"): each run repeats the committed policy's recipe (its models/*.json) with
# another seed, for the step count the committed run reached, one run after another and
# resumable (tools/queue_lib.sh). Seed 1 is the committed checkpoint itself (models/POLICY.h5,
# evaluated only). Every policy is tested on its public Zhao et al. file (`--first 1 --count
# 2000`) under zhao-area and under pct-massflow (test_zhao-area.json, test_pct-massflow.json).
#   tools/seeds.sh BIN OUT RUN...      RUN = policy:seed, policy one of
#     zhao-cut2 zhao-rs zhao-cut1 zhao-cut2-o6 zhao-rs-o6
#   /usr/bin/python3 tools/seeds_table.py OUT     the table
set -uo pipefail
bin=$1 QUEUE_OUT=$2; shift 2
here=$(cd "$(dirname "$0")" && pwd)
source "$here/queue_lib.sh"
root=$here/..
mkdir -p "$QUEUE_OUT"
for run in "$@"; do
  IFS=: read -r policy seed <<< "$run"
  case $policy in
    zhao-cut2) cfg=zhao-cut2-45min steps=17700000 file=cut2 ;;
    zhao-rs) cfg=zhao-rs-30min steps=14500000 file=rs ;;
    zhao-cut1) cfg=zhao-cut1 steps=15000000 file=cut1 ;;
    zhao-cut2-o6) cfg=zhao-cut2-o6 steps=15000000 file=cut2 ;;
    zhao-rs-o6) cfg=zhao-rs-o6 steps=12000000 file=rs ;;
    *) echo "seeds.sh: unknown policy '$policy' in '$run' (zhao-cut2, zhao-rs, zhao-cut1, zhao-cut2-o6, zhao-rs-o6)" >&2; exit 2 ;;
  esac
  name=$policy-seed$seed dir=$QUEUE_OUT/$policy-seed$seed
  if [ "$seed" = 1 ]; then
    [ -f "$dir/done" ] && continue
    mkdir -p "$dir"; best=$root/models/$policy.h5; queue_log "evaluate the committed $best"
  else
    queue_train "$name" "$steps" "$bin" --config "$root/models/$cfg.json" --set seed="$seed" || continue
    best=$dir/checkpoint_best.h5
  fi
  for rule in zhao-area pct-massflow; do
    nice -n 5 "$bin" eval --setting "$policy" --policy "$best" --sequences "$root/../shared/data/zhao2021/$file.csv" \
      --first 1 --count 2000 --set stability=$rule --json > "$dir/test_$rule.json" 2> "$dir/eval_$rule.err" ||
      queue_log "FAILED eval $name $rule"
  done
  queue_done "$name" "$steps"
done
