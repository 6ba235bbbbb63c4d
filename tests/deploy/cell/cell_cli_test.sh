#!/usr/bin/env bash
# `packtree cell` from the command line: a bundle of models/pct-s1.h5 packs a synthetic pick area
# through the in-process fake controller; its placements equal `packtree eval --dump` on the
# measured items; a paused run resumes from its log to the same end; bad inputs fail with one line.
#   cell_cli_test.sh PACKTREE SOURCE_DIR
set -u
# shellcheck source=../../cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"

check "export" "$bin" export "$src/models/pct-s1.h5" --out "$tmp/b.h5"
check "cell" "$bin" cell --bundle "$tmp/b.h5" --robot fake --containers 2 --boxes 30 \
  --log "$tmp/a.jsonl" --items "$tmp/items.csv" --placements "$tmp/a.csv"
check "eval" "$bin" eval --setting pct-s1 --policy "$src/models/pct-s1.h5" \
  --sequences "$tmp/items.csv" --seed 1 --dump "$tmp/eval.csv"
check "cell placements == eval --dump" cmp "$tmp/a.csv" "$tmp/eval.csv"
# The same run paused after 7 boxes and resumed: the same placements.
check "paused" "$bin" cell --bundle "$tmp/b.h5" --robot fake --containers 2 --boxes 30 \
  --max-placements 7 --log "$tmp/b.jsonl" --placements "$tmp/b.csv"
check "resumed" "$bin" cell --bundle "$tmp/b.h5" --robot fake --containers 2 --boxes 30 \
  --resume --log "$tmp/b.jsonl" --placements "$tmp/b.csv"
check "resumed placements == one run's" cmp "$tmp/a.csv" "$tmp/b.csv"
check "dry run" "$bin" cell --bundle "$tmp/b.h5" --dry-run --boxes 10 --log "$tmp/d.jsonl"

expect_fail "only the synthetic camera" cell --bundle "$tmp/b.h5" --camera /no/such/dir \
  --dry-run --log "$tmp/x.jsonl"
expect_fail "no/such.h5" cell --bundle /no/such.h5 --dry-run --log "$tmp/x.jsonl"
expect_fail "cannot open the cell log" cell --bundle "$tmp/b.h5" --dry-run --resume \
  --log "$tmp/none.jsonl"
check "export pct-s2" "$bin" export "$src/models/pct-s2.h5" --setting pct-s2 --out "$tmp/s2.h5"
expect_fail "6 orientations" cell --bundle "$tmp/s2.h5" --dry-run --log "$tmp/x.jsonl"

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
