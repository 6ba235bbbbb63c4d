#!/bin/sh
# PACKTREE_ISA errors (kernels/kernel_path.h): an unknown name, and an ISA this build or CPU
# cannot run, stop the program before any kernel runs with exit status 2 and a message naming the
# variable. Usage: isa_env_test.sh <a kernels test program>
set -u
prog=$1
fails=0
expect_error() {  # value, text the message must contain
  out=$(PACKTREE_ISA=$1 "$prog" --gtest_list_tests 2>&1)
  rc=$?
  if [ "$rc" -ne 2 ]; then
    echo "FAIL: PACKTREE_ISA=$1 exited $rc, expected 2"; fails=$((fails + 1))
  fi
  case $out in
    *"PACKTREE_ISA=$1"*"$2"*) echo "ok: PACKTREE_ISA=$1: $out" ;;
    *) echo "FAIL: PACKTREE_ISA=$1: message lacks '$2': $out"; fails=$((fails + 1)) ;;
  esac
}
expect_error avx1024 "unknown kernel ISA"
# The one named ISA that no build runs: native in a run-time build, baseline in a native one.
if PACKTREE_ISA=native "$prog" --gtest_list_tests >/dev/null 2>&1; then
  expect_error baseline "not in this build"
else
  expect_error native "not in this build"
fi
# A valid choice starts.
if ! PACKTREE_ISA=baseline "$prog" --gtest_list_tests >/dev/null 2>&1 &&
   ! PACKTREE_ISA=native "$prog" --gtest_list_tests >/dev/null 2>&1; then
  echo "FAIL: neither PACKTREE_ISA=baseline nor native starts"; fails=$((fails + 1))
fi
[ "$fails" -eq 0 ]
