#!/usr/bin/env bash
# `packtree cell` from the command line: a bundle of models/pct-s1.h5 on the cell's setting
# cell-s1 (room for the fingers beside every box) packs a synthetic pick area
# through the in-process fake controller; its placements equal `packtree eval --dump` on the
# measured items; a paused run resumes from its log to the same end; a session recorded with the
# container check (--record, --container-check) plays back from its folder (--camera DIR) to the
# same log; a moved box stops the run; bad inputs fail with one line.
#   cell_cli_test.sh PACKTREE SOURCE_DIR
set -u
# shellcheck source=../../cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"

check "export" "$bin" export "$src/models/pct-s1.h5" --setting cell-s1 --out "$tmp/b.h5"
check "cell" "$bin" cell --bundle "$tmp/b.h5" --robot fake --containers 2 --boxes 30 \
  --log "$tmp/a.jsonl" --items "$tmp/items.csv" --placements "$tmp/a.csv"
check "eval" "$bin" eval --setting cell-s1 --policy "$src/models/pct-s1.h5" \
  --sequences "$tmp/items.csv" --seed 1 --dump "$tmp/eval.csv"
check "cell placements == eval --dump" cmp "$tmp/a.csv" "$tmp/eval.csv"
check "render from the cell log" "$bin" render --cell-log "$tmp/a.jsonl" --seq 0 --seq 1 \
  --out "$tmp/cell.png"
check "... a PNG" test -s "$tmp/cell.png"
expect_fail "no sequence (container) with seq = 7" render --cell-log "$tmp/a.jsonl" --seq 7 \
  --out "$tmp/never.png"
expect_fail "give one of --placements and --cell-log" render --cell-log "$tmp/a.jsonl" \
  --placements "$tmp/a.csv" --seq 0 --out "$tmp/never.png"
# The same run paused after 7 boxes and resumed: the same placements.
check "paused" "$bin" cell --bundle "$tmp/b.h5" --robot fake --containers 2 --boxes 30 \
  --max-placements 7 --log "$tmp/b.jsonl" --placements "$tmp/b.csv"
check "resumed" "$bin" cell --bundle "$tmp/b.h5" --robot fake --containers 2 --boxes 30 \
  --resume --log "$tmp/b.jsonl" --placements "$tmp/b.csv"
check "resumed placements == one run's" cmp "$tmp/a.csv" "$tmp/b.csv"
check "dry run" "$bin" cell --bundle "$tmp/b.h5" --dry-run --boxes 10 --log "$tmp/d.jsonl"

# Recorded with the container check, then played back from the folder.
check "recorded" "$bin" cell --bundle "$tmp/b.h5" --robot fake --boxes 20 --container-check 10 \
  --record "$tmp/rec" --log "$tmp/r.jsonl" --placements "$tmp/r.csv"
check "played back" "$bin" cell --bundle "$tmp/b.h5" --robot fake --camera "$tmp/rec" \
  --container-check 10 --log "$tmp/p.jsonl" --placements "$tmp/p.csv"
check "played-back placements == recorded" cmp "$tmp/r.csv" "$tmp/p.csv"
check "played-back log == recorded (but the start line)" \
  cmp <(grep -v '"start"' "$tmp/r.jsonl") <(grep -v '"start"' "$tmp/p.jsonl")
# A box that lands 15 mm off: exit 3 and the differing cells.
"$bin" cell --bundle "$tmp/b.h5" --dry-run --boxes 20 --container-check 10 --nudge 4,15,0 \
  --log "$tmp/n.jsonl" > "$tmp/n.out" 2>&1
rc=$?
check "a moved box stops the run (exit 3)" test "$rc" -eq 3
check "the stop names the cells" grep -q "container check: [0-9]* of 100 cells differ" "$tmp/n.out"

expect_fail "not 'synthetic', 'realsense' or a folder of captures" cell --bundle "$tmp/b.h5" \
  --camera /no/such/dir --dry-run --log "$tmp/x.jsonl"
expect_fail "no RealSense back end" cell --bundle "$tmp/b.h5" --camera realsense --dry-run \
  --log "$tmp/x.jsonl"
expect_fail "intrinsics.json" cell --bundle "$tmp/b.h5" --camera "$tmp" --tool-from-camera \
  "$tmp/rec/tool_from_camera.json" --dry-run --log "$tmp/x.jsonl"
expect_fail "only the synthetic camera moves boxes" cell --bundle "$tmp/b.h5" --camera "$tmp/rec" \
  --nudge 1,2,3 --dry-run --log "$tmp/x.jsonl"
expect_fail "no/such.h5" cell --bundle /no/such.h5 --dry-run --log "$tmp/x.jsonl"
expect_fail "cannot open the cell log" cell --bundle "$tmp/b.h5" --dry-run --resume \
  --log "$tmp/none.jsonl"
check "export pct-s2" "$bin" export "$src/models/pct-s2.h5" --setting pct-s2 --out "$tmp/s2.h5"
expect_fail "6 orientations" cell --bundle "$tmp/s2.h5" --dry-run --log "$tmp/x.jsonl"
# pct-s1 itself (no room for the fingers): the gate refuses the first box the fingers would hit.
check "export pct-s1" "$bin" export "$src/models/pct-s1.h5" --out "$tmp/s1.h5"
"$bin" cell --bundle "$tmp/s1.h5" --dry-run --boxes 60 --log "$tmp/s1.jsonl" > "$tmp/s1.out" 2>&1
rc=$?
check "a policy without room for the fingers is stopped (exit 3)" test "$rc" -eq 3
check "... by the finger check" grep -q "no grip fits: .*come down onto cell" "$tmp/s1.out"

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
