# Shared by the CLI test scripts: `source "$2/tests/cli/expect.sh" "$1" "$2"` at the top of a
# script called as SCRIPT PACKTREE_BINARY SOURCE_DIR sets `bin`, `src`, a temporary folder `tmp`
# (removed at exit) and the counters `pass` and `fail`, and defines:
#   expect_fail "substring of the error" args...: packtree must exit non-zero with exactly one line
#     on stderr that contains the substring;
#   expect_ok args...: packtree must exit 0 (stdout in $tmp/out.txt, stderr in $tmp/err.txt);
#   check "what" command...: any command (or condition) must succeed.
# The script ends with: echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]
if [ $# -ge 2 ]; then
  bin=$1
  src=$2
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  pass=0
  fail=0
fi
run_stderr() {  # run_stderr args...: sets err (packtree's stderr) and rc
  err=$("$bin" "$@" 2>&1 >/dev/null)
  rc=$?
}

expect_fail() {
  local want=$1
  shift
  local err rc lines
  run_stderr "$@"
  lines=$(printf '%s\n' "$err" | grep -c .)
  if [ $rc -ne 0 ] && [[ "$err" == *"$want"* ]] && [ "$lines" -eq 1 ]; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: packtree $* -> rc=$rc, stderr: $err (wanted one line containing '$want')"
  fi
}

expect_ok() {
  if "$bin" "$@" >"$tmp/out.txt" 2>"$tmp/err.txt"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: packtree $* exited non-zero: $(cat "$tmp/err.txt")"
  fi
}

check() {  # the command's output goes where the caller's does (redirect the call to keep it)
  local what=$1
  shift
  if "$@"; then
    pass=$((pass + 1))
  else
    fail=$((fail + 1))
    echo "FAIL: $what"
  fi
}
