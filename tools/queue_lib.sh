# Sourced by tools/ablation.sh and tools/seeds.sh: one resumable training run of a queue of runs
# with fixed step budgets. A run with a checkpoint_last.h5 and no `done` file continues
# (--resume); a finished run is skipped unless its budget (DIR/budget) is below the one asked
# for, then it is extended from its last checkpoint (a resume is bit-identical to one longer
# run). Every step is logged with its time in $QUEUE_OUT/queue.log.
queue_log() { echo "$(date -u +%FT%TZ) $*" >> "$QUEUE_OUT/queue.log"; }

# queue_train NAME STEPS BIN TRAIN-ARGS...: trains $QUEUE_OUT/NAME (log NAME.train.log) with
# --steps STEPS. Status 0: trained now (run the evals, then queue_done); 1: failed; 2: already
# done with at least this budget.
queue_train() {
  local name=$1 steps=$2 bin=$3; shift 3
  local dir=$QUEUE_OUT/$name resume=()
  if [ -f "$dir/done" ]; then
    [ "$(cat "$dir/budget" 2>/dev/null || echo 0)" -ge "$steps" ] && return 2
    rm -f "$dir/done"; queue_log "extend $name to $steps steps"
  fi
  [ -f "$dir/checkpoint_last.h5" ] && resume=(--resume "$dir/checkpoint_last.h5")
  queue_log "start $name ${resume[*]}"
  if ! nice -n 5 "$bin" train "$@" --steps "$steps" --minutes 0 --out "$dir" --test-count 0 \
       "${resume[@]}" >> "$dir.train.log" 2>&1; then
    queue_log "FAILED $name (see $dir.train.log)"; return 1
  fi
}

# queue_done NAME STEPS: marks the run finished with its budget.
queue_done() { echo "$2" > "$QUEUE_OUT/$1/budget"; touch "$QUEUE_OUT/$1/done"; queue_log "done $1"; }
