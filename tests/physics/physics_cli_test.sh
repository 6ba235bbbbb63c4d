#!/usr/bin/env bash
# Usage: physics_cli_test.sh PACKTREE_BINARY SOURCE_DIR
# `packtree physics`: bad inputs exit non-zero with one line naming the file, line or field;
# good inputs print the documented table and JSON; two runs give the same output.
set -u
# shellcheck source=tests/cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"

expect_ok() {  # expect_ok OUT args...: stdout into OUT
  local out=$1
  shift
  if "$bin" "$@" >"$out" 2>"$tmp/err.txt"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: packtree $* exited non-zero: $(cat "$tmp/err.txt")"
  fi
}

check() {  # check "what" condition...
  local what=$1
  shift
  if "$@"; then pass=$((pass + 1)); else
    fail=$((fail + 1))
    echo "FAIL: $what"
  fi
}

# A standing episode (seq 0: full support) and a falling one (seq 1: overhang past the centre).
printf 'seq,idx,x,y,z,l,w,h\n0,0,2,2,0,4,4,3\n0,1,2,2,3,4,4,3\n1,0,2,3,0,2,4,3\n1,1,2,3,3,5,4,1\n' \
  >"$tmp/two.csv"
printf 'seq,idx,x,y,z,l,w,h\n0,0,2,2,0,4,4,3\n0,1,2,2,3,4,4\n' >"$tmp/short.csv"
printf 'seq,idx,x,y,z,l,w,h\n0,0,8,2,0,4,4,3\n' >"$tmp/outside.csv"
printf 'seq,idx,x,y,l,w,h\n' >"$tmp/header.csv"
printf 'seq,idx,l,w,h,density\n0,0,4,4,3,0.5\n0,1,4,4,3,1\n1,0,2,4,3,1\n1,1,1,4,5,1\n' \
  >"$tmp/seqs.csv"
printf 'seq,idx,l,w,h,density\n0,0,4,4,3,0.5\n0,1,4,4,3,1\n' >"$tmp/seqs_missing.csv"
printf 'seq,idx,l,w,h,density\n0,0,4,4,3,0.5\n0,1,4,4,2,1\n1,0,2,4,3,1\n1,1,1,4,5,1\n' \
  >"$tmp/seqs_other.csv"

if "$bin" physics --help >/dev/null 2>&1; then pass=$((pass + 1)); else
  fail=$((fail + 1))
  echo "FAIL: packtree physics --help"
fi
expect_fail "cannot open" physics "$tmp/missing.csv" --setting pct-s1
expect_fail "short.csv:3: expected 8 fields" physics "$tmp/short.csv" --setting pct-s1
expect_fail "header.csv:1: header must be" physics "$tmp/header.csv" --setting pct-s1
expect_fail "outside.csv: seq 0 idx 0 lies outside the bin of setting 'pct-s1'" \
  physics "$tmp/outside.csv" --setting pct-s1
expect_fail "unknown setting 'nope'" physics "$tmp/two.csv" --setting nope
expect_fail "unknown key 'foo'" physics "$tmp/two.csv" --setting pct-s1 --set foo=1
expect_fail "friction must be in [0, 10]" physics "$tmp/two.csv" --setting pct-s1 --friction -1
expect_fail "time_step_s must be in (0, 0.1]" physics "$tmp/two.csv" --setting pct-s1 --time-step 0
expect_fail "release_height_m must be >= 0" physics "$tmp/two.csv" --setting pct-s1 \
  --release-height -0.1
expect_fail "seqs_missing.csv: no sequence with seq = 1" physics "$tmp/two.csv" --setting pct-s1 \
  --sequences "$tmp/seqs_missing.csv"
expect_fail "two.csv: seq 0 idx 1 is not the item of" physics "$tmp/two.csv" --setting pct-s1 \
  --sequences "$tmp/seqs_other.csv"
# pct-s3 draws densities: the placements must be the generated sequences of --seed.
expect_fail "is not the item of the sequence generated with --seed 1" \
  physics "$tmp/two.csv" --setting pct-s3

expect_ok "$tmp/table.txt" physics "$tmp/two.csv" --setting pct-s1
check "table says 50% stand" grep -q "2 episodes, 50.00% stand (1)" "$tmp/table.txt"
check "seq 1 falls at item 1" grep -Eq "^ +1 +2 +no +1 +1 +1 " "$tmp/table.txt"
expect_ok "$tmp/a.json" physics "$tmp/two.csv" --setting pct-s1 --json --sequences "$tmp/seqs.csv"
expect_ok "$tmp/b.json" physics "$tmp/two.csv" --setting pct-s1 --json --sequences "$tmp/seqs.csv"
check "json has the summary" grep -q '"standing_share":0.5' "$tmp/a.json"
check "json names the densities" grep -q 'density column of' "$tmp/a.json"
# Identical apart from the wall time.
strip() { sed -E 's/"wall_seconds":[0-9.e+-]+//' "$1"; }
check "two runs give the same JSON" diff <(strip "$tmp/a.json") <(strip "$tmp/b.json")

# Placements written by `packtree eval --dump` on a density-drawing setting verify with its seed.
expect_ok "$tmp/eval.txt" eval --setting pct-s3 --count 2 --seed 5 --dump "$tmp/s3.csv" --threads 1
expect_ok "$tmp/s3.txt" physics "$tmp/s3.csv" --setting pct-s3 --seed 5 --summary-only
check "pct-s3 densities from the generated sequences" grep -q "generated with seed 5" "$tmp/s3.txt"

echo "physics cli: $pass passed, $fail failed"
[ $fail -eq 0 ]
