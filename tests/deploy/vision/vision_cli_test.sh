#!/usr/bin/env bash
# Usage: vision_cli_test.sh PACKTREE_BINARY SOURCE_DIR
# `packtree measure-accuracy`: bad options exit non-zero with one line naming the option and
# write nothing; a small run prints the table, its JSON parses, --out is written.
set -u
# shellcheck source=tests/cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"


expect_fail "--scenes must be >= 1" measure-accuracy --scenes 0 --out "$tmp/none.md"
expect_fail "--grid-mm must be > 0" measure-accuracy --grid-mm 0
expect_fail "--min-units must be >= 1 and <= --max-units" measure-accuracy --min-units 3 --max-units 2
expect_fail "--width/--height: field 'width' must be in 1..16384" measure-accuracy --width 0
check "no output file after a failure" test ! -e "$tmp/none.md"

check "a small run succeeds" "$bin" measure-accuracy --scenes 5 --seed 3 --width 424 --height 240 \
  --out "$tmp/table.md" >"$tmp/out.txt" 2>"$tmp/err.txt"
check "the table has one row per kind and the total" \
  grep -q '^| all | 5 | ' "$tmp/out.txt"
check "--out holds the same table" grep -q '^| off-grid | 1 | ' "$tmp/table.md"
check "the command line is quoted above the table" \
  grep -q '^packtree measure-accuracy --scenes 5 --seed 3' "$tmp/table.md"
check "--json parses" bash -c "'$bin' measure-accuracy --scenes 2 --width 424 --height 240 --json \
  | /usr/bin/python3 -c 'import json, sys; d = json.load(sys.stdin); assert d[\"rows\"][-1][\"kind\"] == \"all\"'"
check "the same seed gives the same table" bash -c "'$bin' measure-accuracy --scenes 3 --seed 3 \
  --width 424 --height 240 | grep -v '| ms' | sed 's/| [0-9]* |\$//' >'$tmp/a.txt' && '$bin' \
  measure-accuracy --scenes 3 --seed 3 --width 424 --height 240 | sed 's/| [0-9]* |\$//' \
  | grep -v '| ms' >'$tmp/b.txt' && cmp -s '$tmp/a.txt' '$tmp/b.txt'"

echo "vision cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
