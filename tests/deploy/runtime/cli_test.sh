#!/usr/bin/env bash
# Usage: cli_test.sh PACKTREE_BINARY SOURCE_DIR
# `packtree export` and `packtree bundle check|bench`: the bundle opens and its decisions equal
# `packtree eval --dump`'s for the same checkpoint, sequences and seed (pct-s1's committed model
# and a tiny trained model with a diffusion proposer); every bad input exits non-zero with one
# line on stderr and leaves no file behind.
set -u
# shellcheck source=tests/cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"

expect_same() {  # expect_same A B what
  if cmp -s "$1" "$2"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: $3: $1 and $2 differ"
    diff "$1" "$2" | head -5
  fi
}
expect_grep() {  # expect_grep PATTERN FILE what
  if grep -q -- "$1" "$2"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: $3: no '$1' in $(cat "$2")"
  fi
}

model=$src/models/pct-s1.h5
expect_ok export "$model" --out "$tmp/s1.h5" --golden-episodes 2
expect_grep "wrote $tmp/s1.h5: pct-s1" "$tmp/out.txt" "export"
expect_ok bundle check "$tmp/s1.h5"
expect_grep "^OK $tmp/s1.h5: pct-s1" "$tmp/out.txt" "bundle check"
# Bit-identity with eval over whole episodes (20 generated sequences, seed 3).
expect_ok eval --setting pct-s1 --policy "$model" --count 20 --seed 3 --dump "$tmp/eval.csv"
expect_ok bundle bench "$tmp/s1.h5" --episodes 20 --seed 3 --dump "$tmp/runtime.csv" --json
expect_same "$tmp/eval.csv" "$tmp/runtime.csv" "pct-s1: bundle decisions vs eval --dump"
expect_grep '"thread_cpu":{"max_us"' "$tmp/out.txt" "bundle bench --json"

# A tiny trained model with a diffusion proposer (proposals join from update 0).
expect_ok train --setting pct-s1 --set diffusion_samples=4 --set diffusion_steps=20 \
  --set diffusion_sample_steps=4 --set diffusion_join=0 --set warm_updates=1 --set num_envs=8 \
  --set horizon=8 --set minibatch=32 --set dim=16 --set val_sequences=8 --set val_every=2 \
  --steps 256 --test-count 0 --out "$tmp/diffusion"
proposer=$tmp/diffusion/checkpoint_last.h5
expect_ok export "$proposer" --out "$tmp/proposer.h5" --setting pct-s1
expect_grep "with proposals" "$tmp/out.txt" "export of a proposer"
expect_ok eval --setting pct-s1 --policy "$proposer" --count 10 --seed 5 --dump "$tmp/eval_p.csv"
expect_ok bundle bench "$tmp/proposer.h5" --episodes 10 --seed 5 --dump "$tmp/runtime_p.csv"
expect_same "$tmp/eval_p.csv" "$tmp/runtime_p.csv" "proposer: bundle decisions vs eval --dump"

# Refusals: one line each, no file left behind.
expect_fail "no such file" export "$tmp/none.h5" --out "$tmp/never.h5"
expect_fail "unknown setting" export "$model" --out "$tmp/never.h5" --setting pct-s9
expect_fail "golden episodes: 0" export "$model" --out "$tmp/never.h5" --golden-episodes 0
expect_fail "cannot" export "$model" --out "$tmp/no/such/dir/b.h5"
if ls "$tmp"/never.h5* "$tmp"/no 2>/dev/null | grep -q .; then
  fail=$((fail + 1))
  echo "FAIL: a refused export left a file behind"
else
  pass=$((pass + 1))
fi
head -c 2000 "$tmp/s1.h5" >"$tmp/cut.h5"
expect_fail "truncated" bundle check "$tmp/cut.h5"
cp "$tmp/s1.h5" "$tmp/flipped.h5"
printf 'X' | dd of="$tmp/flipped.h5" bs=1 seek=1500 conv=notrunc status=none
expect_fail "SHA-256 mismatch" bundle check "$tmp/flipped.h5"
expect_fail "no bundle trailer" bundle check "$model"
expect_fail "no such file" bundle bench "$tmp/none.h5"
expect_fail "--episodes must be positive" bundle bench "$tmp/s1.h5" --episodes 0

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
