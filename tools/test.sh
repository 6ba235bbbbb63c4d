#!/usr/bin/env bash
# Set up, build and run every test (docs/reliability.md). Every build uses -Werror
# (PACKTREE_WERROR: no compiler warning, GCC or clang):
#   1. Release build, the whole suite (labels core, kernels, python,
#      rollout, train, tools, cli, fuzz, stress, mpi; the stress run is bounded by
#      PACKTREE_STRESS_STEPS, default 1,000,000 steps here);
#   2. AddressSanitizer + UndefinedBehaviorSanitizer build, the whole suite except `stress` and
#      `mpi` (OpenMPI's own allocations at exit fail LSan);
#   3. ThreadSanitizer build, the rollout and train tests and those labelled threads (the fake UR
#      controller's server thread) on one CPU (the HDF5 writer thread and other std::threads;
#      oneTBB is not instrumented, see docs/reliability.md);
#   4. libFuzzer build (clang, ASan + UBSan), every fuzz target for PACKTREE_FUZZ_SECONDS (60)
#      from its committed seed corpus;
#   5. the model layer alone (-DPACKTREE_BUILD_ROLLOUT=OFF: no oneTBB is even searched for), its
#      tests (label model), among them the model-only online episode program.
# Prints ctest's summary for each ctest run and a time per stage. Every stage runs even if an
# earlier one failed; the exit status is non-zero if any failed.
# Set PACKTREE_TEST_STAGES to a subset of "release asan tsan fuzz model" to run only those.
set -uo pipefail
cd "$(dirname "$0")/.."
# Sanitizer and fuzz builds: line tables only (-g1 is all a sanitizer's stack trace needs) and, for
# ASan + UBSan, -O1 (the optimisation level ASan's authors recommend): about 45% less compile time
# than -O2 -g on the Eigen-heavy units (docs/reliability.md).
asan_flags=(-DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG")
g1_flags=(-DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG")
jobs=$(nproc)
start=$(date +%s)
stages=${PACKTREE_TEST_STAGES:-release asan tsan fuzz model}
export PACKTREE_STRESS_STEPS=${PACKTREE_STRESS_STEPS:-1000000}
fuzz_seconds=${PACKTREE_FUZZ_SECONDS:-60}
failed=()
timing=()

want() { [[ " $stages " == *" $1 "* ]]; }
# run_stage NAME FUNCTION: runs FUNCTION with `set -e` semantics inside a subshell.
run_stage() {
  local name=$1 fn=$2 t0
  t0=$(date +%s)
  echo "== $name"
  # Not in an `if` condition: that would switch off set -e inside the subshell.
  (set -e; "$fn")
  local rc=$?
  [ "$rc" -eq 0 ] || failed+=("$name (exit $rc)")
  timing+=("$name $(( $(date +%s) - t0 )) s")
}

release() {
  # -DPACKTREE_WERROR=ON: the build must stay free of compiler warnings (docs/testing.md).
  PACKTREE_BUILD_DIR=build bash tools/setup.sh -DPACKTREE_BUILD_TESTS=ON -DPACKTREE_WERROR=ON
  cd build && ctest --output-on-failure -j"$jobs" --timeout 1800
}

asan() {
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo "${asan_flags[@]}" -DPACKTREE_SANITIZE=address \
        -DPACKTREE_BUILD_BENCHMARKS=OFF -DPACKTREE_WERROR=ON >/dev/null
  cmake --build build-asan -j"$jobs"
  # tests/lsan.supp: HDF5's own strdup'd strings (H5MM_xstrdup), kept past exit by the library.
  cd build-asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
    LSAN_OPTIONS="suppressions=$PWD/../tests/lsan.supp" \
    ctest --output-on-failure -j"$jobs" --timeout 1800 -LE '^(stress|mpi)$'
  # The mpi label without LeakSanitizer: OpenMPI's MPI_Init + MPI_Finalize alone leave ~120 kB
  # in ~3,300 allocations that LSan reports (Debian's OpenMPI 4.1.4, 2 ranks). Address and UB
  # checks stay on, in the test and in every rank mpirun starts (they inherit the environment).
  ASAN_OPTIONS=detect_leaks=0 UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --output-on-failure --timeout 1800 -L '^mpi$'
}

tsan() {
  cmake -S . -B build-tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo "${g1_flags[@]}" -DPACKTREE_SANITIZE=thread \
        -DPACKTREE_BUILD_BENCHMARKS=OFF -DPACKTREE_WERROR=ON >/dev/null
  # Only the test programs labelled rollout or train (test name = target name) and their deps.
  local targets
  targets=$(cd build-tsan && ctest -N -L '^(rollout|train|threads)$' 2>/dev/null | awk '/Test +#[0-9]+:/ {print $3}')
  [ -n "$targets" ]
  # shellcheck disable=SC2086
  cmake --build build-tsan -j"$jobs" --target $targets
  # Debian's libtbb12 is not instrumented: TSan cannot see the happens-before edges of oneTBB's
  # task spawn / wait and reports every cross-thread access inside a parallel_for body (846
  # reports on the first run, docs/reliability.md). The tests therefore run on one CPU (taskset),
  # where oneTBB starts no worker threads; the HDF5 writer thread and every other std::thread are
  # checked in full.
  cd build-tsan && \
    TSAN_OPTIONS="suppressions=$PWD/../tests/stress/tsan.supp halt_on_error=1 second_deadlock_stack=1" \
    taskset -c 0 ctest --output-on-failure -j"$jobs" --timeout 1800 -L '^(rollout|train|threads)$'
}

fuzz() {
  CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo "${g1_flags[@]}" \
        -DPACKTREE_BUILD_FUZZERS=ON -DPACKTREE_BUILD_TESTS=OFF -DPACKTREE_BUILD_BENCHMARKS=OFF \
        -DPACKTREE_WERROR=ON >/dev/null
  cmake --build build-fuzz -j"$jobs" --target packtree_fuzzers
  bash tests/fuzz/run_fuzzers.sh build-fuzz "$fuzz_seconds" "$jobs"
}

model() {
  # The robot PC's build: core, kernels and model without rollout/train/tools (docs/architecture.md).
  cmake -S . -B build-model -DCMAKE_BUILD_TYPE=Release -DPACKTREE_BUILD_ROLLOUT=OFF \
        -DPACKTREE_BUILD_BENCHMARKS=OFF -DPACKTREE_WERROR=ON >/dev/null
  if grep -q '^TBB_DIR:PATH=/' build-model/CMakeCache.txt; then
    echo "test.sh: the model-only build looked up oneTBB"; exit 1
  fi
  cmake --build build-model -j"$jobs"
  cd build-model && ctest --output-on-failure -j"$jobs" -L model
}

if want release; then run_stage "Release build and tests" release; fi
if want asan; then run_stage "AddressSanitizer + UndefinedBehaviorSanitizer build and tests" asan; fi
if want tsan; then run_stage "ThreadSanitizer build, rollout and train tests" tsan; fi
if want fuzz; then run_stage "libFuzzer build and ${fuzz_seconds} s per fuzz target" fuzz; fi
if want model; then run_stage "Model layer alone (no rollout, train, oneTBB) and its tests" model; fi

for t in "${timing[@]}"; do echo "== time: $t"; done
total=$(( $(date +%s) - start ))
if [ ${#failed[@]} -gt 0 ]; then
  for f in "${failed[@]}"; do echo "== FAILED: $f"; done
  echo "== some tests failed (total ${total} s)"
  exit 1
fi
echo "== all tests passed in ${total} s"
