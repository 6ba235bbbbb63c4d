#!/usr/bin/env bash
# Usage: seeds_table_test.sh SOURCE_DIR
# tools/seeds_table.py on a tools/seeds.sh folder made by hand: the per-seed rows, the mean and
# standard deviation over training seeds, the --json file, and tools/make_results.sh rendering
# that file beside the learned rows (re-rendering a kept run with REUSE_JSONL, no evals).
set -u
src=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
check() {  # check WHAT PATTERN FILE
  if grep -qF -- "$2" "$3"; then echo "ok: $1"; else echo "FAIL: $1: '$2' not in $3"; cat "$3"; fail=1; fi
}
runs=$tmp/seeds
# zhao-rs over training seeds 1-3 (60, 62, 64% under zhao-area: mean 62.00, sd 2.00), seed 1
# the committed checkpoint (no train_log.csv); zhao-cut2 with one seed; an unfinished seed 4.
for s in 1 2 3 4; do
  d=$runs/zhao-rs-seed$s; mkdir -p "$d"
  u=$((58 + 2 * s))
  echo "{\"utilization\": 0.$u, \"num\": 14.5}" > "$d/test_zhao-area.json"
  echo "{\"utilization\": 0.7$s, \"num\": 16.0}" > "$d/test_pct-massflow.json"
  if [ "$s" != 1 ]; then
    printf 'update,env_steps,wall_s,best_val_uti\n1,2048,0.5,0.5\n7080,14500000,600.0,0.6%s\n' "$s" > "$d/train_log.csv"
  fi
  [ "$s" != 4 ] && touch "$d/done"
done
mkdir -p "$runs/zhao-cut2-seed1" && touch "$runs/zhao-cut2-seed1/done"
echo '{"utilization": 0.6867, "num": 18.2}' > "$runs/zhao-cut2-seed1/test_zhao-area.json"
echo 0123abc > "$runs/binary_commit"

/usr/bin/python3 "$src/tools/seeds_table.py" "$runs" --json "$tmp/seeds.json" > "$tmp/table.md" 2>&1 ||
  { echo "FAIL: seeds_table.py exited $?"; cat "$tmp/table.md"; fail=1; }
check "a trained seed's row" "| zhao-rs | 2 | zhao-area | 62.00% / 14.5 | 14.5 M | 10.0 min | 62.00% |" "$tmp/table.md"
check "the committed seed's row" "| zhao-rs | 1 | zhao-area | 60.00% / 14.5 | committed | see above | see above |" "$tmp/table.md"
check "mean and sd over three seeds" "| zhao-rs | zhao-area | 3 | 62.00% ± 2.00 |" "$tmp/table.md"
check "one seed: no sd" "| zhao-cut2 | zhao-area | 1 | 68.67% |" "$tmp/table.md"
if grep -q "| zhao-rs | 4 |" "$tmp/table.md"; then echo "FAIL: an unfinished run was counted"; fail=1; fi
check "the json summary" '"sd": 2.0' "$tmp/seeds.json"
check "the binary commit" '"binary_commit": "0123abc"' "$tmp/seeds.json"

# make_results.sh renders the spread beside the committed policy's rows.
cat > "$tmp/kept.jsonl" <<'JSON'
{"setting": "zhao-rs", "policy": "models/zhao-rs.h5", "utilization": 0.6046, "variance_x1e3": 11.2, "num": 14.6, "ms_per_item": 0.1, "episodes": 2000}
{"setting": "zhao-cut2", "policy": "models/zhao-cut2.h5", "utilization": 0.6867, "variance_x1e3": 14.1, "num": 18.2, "ms_per_item": 0.2, "episodes": 2000}
{"setting": "zhao-rs", "policy": "models/zhao-rs.h5", "utilization": 0.6046, "variance_x1e3": 11.2, "num": 14.6, "ms_per_item": 0.1, "episodes": 2000, "table": "table2", "row": "zhao-rs|models/zhao-rs.h5|zhao-area"}
{"setting": "zhao-rs", "policy": "models/zhao-rs.h5", "utilization": 0.6709, "variance_x1e3": 11.2, "num": 16.1, "ms_per_item": 0.1, "episodes": 2000, "table": "table2", "row": "zhao-rs|models/zhao-rs.h5|pct-massflow"}
{"wall_seconds": 1, "cpu_seconds": 1, "load_average": "0 0 0"}
JSON
if ! REUSE_JSONL=$tmp/kept.jsonl SEEDS=$tmp/seeds.json OUT=$tmp/results.md bash "$src/tools/make_results.sh" > "$tmp/make.log" 2>&1; then
  echo "FAIL: make_results.sh exited non-zero"; cat "$tmp/make.log"; fail=1
fi
check "the trained-policy row's spread" "| zhao-rs | \`models/zhao-rs.h5\` | 60.46 | 11.20 | 14.6 | 0.100 | 62.00 ± 2.00 (3) | 62.1 | -1.64 |" "$tmp/results.md"
check "a single run says so" "| zhao-cut2 | \`models/zhao-cut2.h5\` | 68.67 | 14.10 | 18.2 | 0.200 | one run |" "$tmp/results.md"
check "the Table 2 row's spread under both rules" "| 62.00 ± 2.00 (3) / 72.00 ± 1.00 (3) |" "$tmp/results.md"
[ "$fail" = 0 ] && echo "seeds_table_test: all passed"
exit "$fail"
