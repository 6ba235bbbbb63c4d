#!/usr/bin/env bash
# The diffusion ablations of docs/learned_results.md ("Diffusion ablations"), one run after another,
# resumable: a run with a checkpoint_last.h5 and no `done` file continues (--resume); a finished run
# is skipped. Every run has a fixed step budget (so load on a shared machine cannot change its
# result), chosen as 10 minutes of that arm's training throughput on a quiet machine
# (docs/benchmarks.md, "quiet machine"): EMS only 12,681 steps/s -> 7.6 M steps; EMS + 16 proposals
# 5,810 steps/s -> 3.5 M steps. A finished run whose budget (OUT/RUN/budget) is below today's is
# extended from its last checkpoint (tools/queue_lib.sh). After training: `eval` of the best
# checkpoint on 2,000 test sequences of seeds 1 and 2 (test_seed1.json, test_seed2.json).
# The proposer arms pass diffusion_hbar=recompute, the denoiser conditioning every arm had before
# that key existed (its default became `rollout`), so a later build continues the same study;
# BIN must therefore know the key (a build from 2026-12-24 on).
#   tools/ablation.sh BIN OUT RUN...      RUN = arm:setting:seed, arm one of
#     ems     (3) w/o SW-GAN and diffusion: today's EMS-only policy
#     full    (1) SW-GAN + diffusion, union of EMS leaves and 16 proposals
#     dfonly  (4) diffusion only: no heuristic candidates (scheme=none)
#     plain   (2) w/o SW-GAN: plain attention (encoder=gat, no distance penalty), diffusion on its hbar
#     taken   full, with the denoiser learning every decision taken (diffusion_target=taken)
#     joint   full, with the denoiser's gradient into the encoder (diffusion_condition=joint)
set -uo pipefail
bin=$1 QUEUE_OUT=$2; shift 2
here=$(cd "$(dirname "$0")" && pwd)
source "$here/queue_lib.sh"
cfg=$here/../models/pct-s1.json
mkdir -p "$QUEUE_OUT"
for run in "$@"; do
  IFS=: read -r arm setting seed <<< "$run"
  name=$arm-$setting-seed$seed dir=$QUEUE_OUT/$arm-$setting-seed$seed
  case $arm in
    ems) extra=(); steps=7600000 ;;
    full) extra=(--set diffusion_samples=16 --set diffusion_hbar=recompute --set diffusion_join=0.25); steps=3500000 ;;
    dfonly) extra=(--set diffusion_samples=16 --set diffusion_hbar=recompute --set setting.scheme=none --set warm_updates=0); steps=3500000 ;;
    plain) extra=(--set diffusion_samples=16 --set diffusion_hbar=recompute --set diffusion_join=0.25 --set encoder=gat); steps=3500000 ;;
    taken) extra=(--set diffusion_samples=16 --set diffusion_hbar=recompute --set diffusion_join=0.25 --set diffusion_target=taken); steps=3500000 ;;
    joint) extra=(--set diffusion_samples=16 --set diffusion_hbar=recompute --set diffusion_join=0.25 --set diffusion_condition=joint); steps=3500000 ;;
    *) echo "ablation.sh: unknown arm '$arm' in '$run' (ems, full, dfonly, plain, taken, joint)" >&2; exit 2 ;;
  esac
  queue_train "$name" "$steps" "$bin" --config "$cfg" --setting "$setting" --set seed="$seed" "${extra[@]}" ||
    continue
  evalset=(--set capacity.max_candidates=50)
  [ "$arm" = dfonly ] && evalset+=(--set scheme=none)
  for s in 1 2; do
    nice -n 5 "$bin" eval --setting "$setting" --policy "$dir/checkpoint_best.h5" --count 2000 --seed $s \
      "${evalset[@]}" --json > "$dir/test_seed$s.json" 2> "$dir/eval$s.err" ||
      queue_log "FAILED eval $name seed $s"
  done
  queue_done "$name" "$steps"
done
