#!/usr/bin/env bash
# Usage: cli_test.sh PACKTREE_BINARY SOURCE_DIR
# Every bad input must exit non-zero with one line on stderr naming the problem, and leave no
# output file behind; good inputs must produce the documented outputs.
set -u
# shellcheck source=tests/cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"


printf 'seq,idx,l,w,h\n0,0,1,1,1\n0,1,2,2\n' >"$tmp/short.csv"
printf 'seq,idx,l,w,h\n0,0,1,1,1\n0,1,2,2,0\n' >"$tmp/zero.csv"
printf 'seq,idx,l,w,h\n0,0,1,1,1\n0,1,11,12,13\n' >"$tmp/big.csv"
printf 'seq,idx,l,w\n' >"$tmp/header.csv"
printf 'seq,idx,l,w,h\n0,0,1,1,1\n0,1,2,2' >"$tmp/trunc.csv"

expect_fail "short.csv:3: expected 5 fields" eval --setting pct-s1 --sequences "$tmp/short.csv"
expect_fail "trunc.csv:3: expected 5 fields, found 4 (truncated last line?)" eval --setting pct-s1 --sequences "$tmp/trunc.csv" --dump "$tmp/trunc_out.csv"
expect_fail "zero.csv:3: h must be positive" eval --setting pct-s1 --sequences "$tmp/zero.csv"
expect_fail "item 1 (11x12x13) is larger than the bin" eval --setting pct-s1 --sequences "$tmp/big.csv"
expect_fail "header.csv:1: header must be" eval --setting pct-s1 --sequences "$tmp/header.csv"
expect_fail "cannot open" eval --setting pct-s1 --sequences "$tmp/missing.csv"
expect_fail "unknown setting 'nope'" eval --setting nope --count 2
expect_fail "unknown heuristic 'nope'" eval --setting pct-s1 --policy heuristic:nope --count 2
expect_fail "must be heuristic:NAME" eval --setting pct-s1 --policy whatever --count 2
expect_fail "unknown key 'foo'" eval --setting pct-s1 --set foo=1 --count 2
expect_fail "/no/such/dir/out.csv" eval --setting pct-s1 --count 2 --dump /no/such/dir/out.csv
expect_fail "/no/such/dir/seq.csv" dataset --setting pct-s1 --count 2 --out /no/such/dir/seq.csv
expect_fail "--count must be positive" dataset --setting pct-s1 --count 0 --out "$tmp/never.csv"
if [ -e "$tmp/never.csv" ] || [ -e "$tmp/trunc_out.csv" ] || ls "$tmp" | grep -q '\.tmp\.'; then
  fail=$((fail + 1)); echo "FAIL: a failed command left a file behind"
else
  pass=$((pass + 1))
fi

# Good paths: dataset -> eval on the file equals eval on the generated sequences.
expect_ok dataset --setting pct-s1 --count 20 --seed 5 --out "$tmp/s1.csv"
expect_ok eval --setting pct-s1 --sequences "$tmp/s1.csv" --json --dump "$tmp/p1.csv" --seed 5
a=$(sed -E 's/"(ms_per_item|wall_seconds|sequences)":[^,}]*,?//g' "$tmp/out.txt")
expect_ok eval --setting pct-s1 --count 20 --seed 5 --json --threads 1
b=$(sed -E 's/"(ms_per_item|wall_seconds|sequences|threads)":[^,}]*,?//g' "$tmp/out.txt")
a=$(printf '%s' "$a" | sed -E 's/"threads":[^,}]*,?//g')
if [ "$a" = "$b" ]; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: file vs generated differ: $a vs $b"; fi
if head -1 "$tmp/p1.csv" | grep -qx 'seq,idx,x,y,z,l,w,h'; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: placements header"; fi
# --end-on-fallback (the PCT heuristic code's episode end) can only end episodes earlier.
expect_ok eval --setting pct-s1 --policy heuristic:lsah-ref --count 50 --json
num_default=$(sed -E 's/.*"num":([0-9.e+-]+).*/\1/' "$tmp/out.txt")
expect_ok eval --setting pct-s1 --policy heuristic:lsah-ref --count 50 --json --end-on-fallback
num_ref=$(sed -E 's/.*"num":([0-9.e+-]+).*/\1/' "$tmp/out.txt")
if grep -q '"end_on_fallback":true' "$tmp/out.txt" && awk -v a="$num_ref" -v b="$num_default" 'BEGIN{exit !(a < b)}'; then
  pass=$((pass + 1))
else
  fail=$((fail + 1)); echo "FAIL: --end-on-fallback: num $num_ref vs $num_default, $(cat "$tmp/out.txt")"
fi
expect_ok eval --setting pct-s3 --count 5 --set scheme=ev
# A checkpoint evaluated on another setting or cap says so on stderr (models/pct-s1.h5 was trained
# on pct-s1 with capacity.max_candidates=50) and still runs; on its own setting and cap it is quiet.
expect_note() {  # expect_note "substring or empty for none" args...
  local want=$1
  shift
  local err rc
  run_stderr "$@"
  if [ $rc -eq 0 ] && { { [ -z "$want" ] && [ -z "$err" ]; } || { [ -n "$want" ] && [[ "$err" == *"$want"* ]]; }; }; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1)); echo "FAIL: packtree $* -> rc=$rc, stderr: '$err' (wanted '$want')"
  fi
}
expect_note "pct-s1.h5 was trained with capacity.max_candidates=50 and is evaluated with 100" \
  eval --setting pct-s1 --policy "$src/models/pct-s1.h5" --count 3
expect_note "pct-s1.h5 was trained on pct-s1 and is evaluated on pct-s3" \
  eval --setting pct-s3 --policy "$src/models/pct-s1.h5" --count 3 --set capacity.max_candidates=50
expect_note "" eval --setting pct-s1 --policy "$src/models/pct-s1.h5" --count 3 --set capacity.max_candidates=50
# Densities of a sequence file: eval says which it uses whenever there is a choice.
printf 'seq,idx,l,w,h,density\n0,0,2,2,2,0.5\n0,1,3,3,3,2\n' >"$tmp/dens.csv"
expect_note "dens.csv has a density column: using the file's densities, not pct-s1's constant 1" \
  eval --setting pct-s1 --sequences "$tmp/dens.csv"
expect_note "dens.csv has a density column: using pct-s1's constant density 1 instead" \
  eval --setting pct-s1 --sequences "$tmp/dens.csv" --density setting
expect_note "s1.csv has no density column: every item has density 1" \
  eval --setting pct-s3 --sequences "$tmp/s1.csv"
expect_note "" eval --setting pct-s1 --sequences "$tmp/s1.csv"
expect_fail "--density setting: pct-s3 draws densities at random" \
  eval --setting pct-s3 --sequences "$tmp/dens.csv" --density setting
# A policy committed under the old name seed-e1 (now seed-c1) says so on the new seed-e1.
expect_note "was trained on seed-e1 as defined before that name went to the seed paper's Table 1" \
  eval --setting seed-e1 --policy "$src/models/seed-c1.h5" --count 2
expect_ok settings
expect_ok eval --help
# packtree plot: overlays train_log.csv files; bad logs name the file and line, write nothing.
header='update,env_steps,wall_s,steps_per_s,train_uti,val_uti,best_val_uti,policy_loss,value_loss,entropy,approx_kl,bc_coef'
printf '%s\n1,2048,0.2,10000,0.5,-1,-1,0,1,2,0,1\n2,4096,0.4,10000,0.55,0.6,0.6,0,1,2,0,1\n3,6144,0.6,10000,0.58,0.62,0.62,0,1,2,0,0\n' "$header" >"$tmp/log.csv"
printf '%s\n1,2048,0.2,10000,0.5,-1,-1,0,1,2,0,1\n2,oops\n' "$header" >"$tmp/badlog.csv"
expect_fail "badlog.csv:3: not a train_log.csv row" plot --log "$tmp/badlog.csv" --out "$tmp/bad.png"
expect_fail "s1.csv:1: not a train_log.csv header" plot --log "$tmp/s1.csv" --out "$tmp/bad.png"
expect_fail "nolog.csv: cannot open the training log" plot --log "$tmp/nolog.csv" --out "$tmp/bad.png"
if [ -e "$tmp/bad.png" ]; then fail=$((fail + 1)); echo "FAIL: plot left bad.png behind"; fi
expect_ok plot --log "$tmp/log.csv=with warm start" --log "$tmp/log.csv=without" --out "$tmp/curves.png" --title "pct-s1"
size=$(python3 -c 'import struct,sys; d=open(sys.argv[1],"rb").read(24); print(*struct.unpack(">II", d[16:24]))' "$tmp/curves.png" 2>/dev/null)
if [ "$size" = "1000 420" ]; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: plot PNG size '$size', wanted '1000 420'"; fi

# A repeated train option takes its last value (tools/run.sh appends the user's options to its own).
expect_ok train --config "$src/models/pct-s1.json" --steps 100000 --out "$tmp/never" --steps 2048 \
  --test-count 5 --out "$tmp/train_last"
if [ -f "$tmp/train_last/checkpoint_last.h5" ] && [ ! -e "$tmp/never" ]; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: repeated --out did not take the last value"; fi

# Ctrl-C: the run stops after the update, saves checkpoint_last.h5, skips the test table and
# exits 130, leaving no temporary file.
"$bin" train --config "$src/models/pct-s1.json" --steps 100000000 --test-count 5 \
  --out "$tmp/sigint" >"$tmp/sigint.out" 2>"$tmp/sigint.err" &
train_pid=$!
for _ in $(seq 1 600); do  # until the log has a row past the header (at most 60 s)
  [ -f "$tmp/sigint/train_log.csv" ] && [ "$(wc -l <"$tmp/sigint/train_log.csv")" -ge 2 ] && break
  sleep 0.1
done
kill -INT "$train_pid"
wait "$train_pid"
rc=$?
if [ $rc -eq 130 ] && [ -f "$tmp/sigint/checkpoint_last.h5" ] && grep -q "^interrupted after" "$tmp/sigint.out" &&
   grep -q "the test table was skipped" "$tmp/sigint.out" && ! grep -q "^Test (" "$tmp/sigint.out" &&
   grep -q "stopping after this update" "$tmp/sigint.err" &&
   [ -z "$(find "$tmp/sigint" -name '*.tmp*')" ]; then
  pass=$((pass + 1))
else
  fail=$((fail + 1))
  echo "FAIL: Ctrl-C on train -> rc=$rc, stdout: $(cat "$tmp/sigint.out"), stderr: $(cat "$tmp/sigint.err")"
fi

# The diffusion proposer from the command line: a short training, its checkpoint evaluated with its
# proposals, the decision benchmark, and a bad key named.
expect_ok train --setting pct-s1 --set diffusion_samples=4 --set diffusion_steps=20 \
  --set diffusion_sample_steps=4 --set diffusion_join=0 --set warm_updates=1 --set num_envs=8 \
  --set horizon=8 --set minibatch=32 --set dim=16 --set val_sequences=8 --set val_every=2 \
  --steps 256 --test-count 0 --out "$tmp/diffusion"
expect_ok eval --setting pct-s1 --policy "$tmp/diffusion/checkpoint_last.h5" --count 5 --json
expect_ok bench decide --setting pct-s1 --proposals 4 --episodes 1 --json
expect_fail "diffusion_target" train --setting pct-s1 --set diffusion_samples=4 \
  --set diffusion_target=best --steps 64 --out "$tmp/never_diffusion"
# One stored decision drawn with its leaves (the replay keeps the last update's transitions).
expect_ok replay render "$tmp/diffusion/replay.h5" --episode 8 --step 0 --out "$tmp/decision.png"
expect_fail "has no stored step 999" replay render "$tmp/diffusion/replay.h5" --episode 8 \
  --step 999 --out "$tmp/never.png"
# Diffusion only (scheme none): trains with no scheme leaf at all, evaluates, and refuses a warm start.
expect_ok train --setting pct-s1 --set setting.scheme=none --set diffusion_samples=4 \
  --set diffusion_steps=20 --set diffusion_sample_steps=4 --set warm_updates=0 --set num_envs=8 \
  --set horizon=8 --set minibatch=32 --set dim=16 --set val_sequences=8 --set val_every=2 \
  --steps 256 --test-count 0 --out "$tmp/diffusion_only"
expect_ok eval --setting pct-s1 --set scheme=none --policy "$tmp/diffusion_only/checkpoint_last.h5" \
  --count 5 --json
expect_ok replay verify "$tmp/diffusion_only/replay.h5"
expect_fail "warm_updates" train --setting pct-s1 --set setting.scheme=none \
  --set diffusion_samples=4 --set warm_updates=3 --steps 64 --out "$tmp/never_diffusion"

if [ -f "$src/../shared/data/zhao2021/cut2.csv" ]; then
  expect_ok eval --setting zhao-cut2 --sequences "$src/../shared/data/zhao2021/cut2.csv" --first 1 --count 50
fi

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
