#!/usr/bin/env bash
# Regenerates the physics table of docs/physics.md: for every setting, policy and stability rule,
# `packtree eval` packs COUNT generated test sequences (seed 1) with the rule (--set stability=),
# and `packtree physics` verifies the placements in Bullet (default options).
# Usage: tools/make_physics_table.sh [BUILD_DIR] [COUNT] [OUT_DIR]
#   RULES="none zhao-area ..." and SETTINGS="pct-s1 ..." (environment) choose the rows;
#   JOBS (default 2) cells run side by side, each niced and single-threaded;
#   STRESS=0 skips the second physics run of every cell with harsher constants (friction 0.3,
#   a 3 cm release drop: the "harsh" column).
# Writes OUT_DIR/<setting>__<policy>__<rule>.{csv,eval.json,physics.json} and prints the
# markdown table (also OUT_DIR/table.md). The time step is given as 0.00416667 s, the 6-digit
# rounding of the default 1/240 s that the table in docs/physics.md was measured with, so that
# the command regenerates it bit for bit.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
count=${2:-100}
out=${3:-$build/physics_table}
bin=$build/tools/packtree
rules=${RULES:-none zhao-area pct-massflow com-hull}
settings=${SETTINGS:-pct-s1 pct-s3 seed-e1 zhao-cut2}
jobs=${JOBS:-2}
mkdir -p "$out"

# The committed policy of each setting (seed-e1 has none: seed-c1's, trained on integer sides
# in [10, 50], a superset of seed-e1's {10, 20, ..., 50}).
model_for() {
  case $1 in
    pct-s1) echo models/pct-s1.h5 ;;
    pct-s3) echo models/pct-s3.h5 ;;
    seed-e1) echo models/seed-c1.h5 ;;
    zhao-cut2) echo models/zhao-cut2.h5 ;;
  esac
}

cells=()
for s in $settings; do
  for p in heuristic:onlinebph "$(model_for "$s")"; do
    for r in $rules; do cells+=("$s $p $r"); done
  done
done

run_cell() {  # run_cell SETTING POLICY RULE
  local s=$1 p=$2 r=$3
  local tag="${s}__$(basename "${p#heuristic:}" .h5)__${r}"
  [ -s "$out/$tag.physics.json" ] && return 0  # done before (delete OUT_DIR to rerun)
  if [ ! -s "$out/$tag.eval.json" ] || [ ! -s "$out/$tag.csv" ]; then
    nice -n 10 "$bin" eval --setting "$s" --policy "$p" --set "stability=$r" --count "$count" \
      --seed 1 --threads 1 --dump "$out/$tag.csv" --json >"$out/$tag.eval.json.tmp" 2>/dev/null
    mv "$out/$tag.eval.json.tmp" "$out/$tag.eval.json"
  fi
  nice -n 10 "$bin" physics "$out/$tag.csv" --setting "$s" --set "stability=$r" --seed 1 \
    --time-step 0.00416667 --json >"$out/$tag.physics.json.tmp" 2>/dev/null
  mv "$out/$tag.physics.json.tmp" "$out/$tag.physics.json"
  echo "done $tag" >&2
}
harsh_cell() {  # harsh_cell SETTING POLICY RULE: the same placements, harsher physics
  local s=$1 p=$2 r=$3
  local tag="${s}__$(basename "${p#heuristic:}" .h5)__${r}"
  [ -s "$out/$tag.harsh.json" ] && return 0
  nice -n 10 "$bin" physics "$out/$tag.csv" --setting "$s" --set "stability=$r" --seed 1 \
    --time-step 0.00416667 --friction 0.3 --release-height 0.03 --json --summary-only >"$out/$tag.harsh.json.tmp" 2>/dev/null
  mv "$out/$tag.harsh.json.tmp" "$out/$tag.harsh.json"
  echo "done harsh $tag" >&2
}
export -f run_cell harsh_cell
export out bin count
printf '%s\n' "${cells[@]}" | xargs -P "$jobs" -L 1 bash -c 'run_cell $0 $1 $2'
if [ "${STRESS:-1}" != 0 ]; then
  printf '%s\n' "${cells[@]}" | xargs -P "$jobs" -L 1 bash -c 'harsh_cell $0 $1 $2'
fi

python3 tools/physics_table.py "$out" $settings -- $rules | tee "$out/table.md"
