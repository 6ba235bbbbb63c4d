# Shared by the CLI test scripts (sourced): `bin`, `pass` and `fail` are the caller's.
# expect_fail "substring of the error" args...: packtree must exit non-zero with exactly one line
# on stderr that contains the substring.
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
