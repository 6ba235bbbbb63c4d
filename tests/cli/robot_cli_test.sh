#!/usr/bin/env bash
# Usage: robot_cli_test.sh PACKTREE_BINARY SOURCE_DIR
# `packtree calibrate` and `packtree fake-robot` (docs/deploy_robot.md): good inputs write the
# documented files, bad ones exit non-zero with one line naming the file and field and leave
# nothing behind.
set -u
# shellcheck source=tests/cli/expect.sh
source "$2/tests/cli/expect.sh" "$1" "$2"

printf '{"origin": [0.42, -0.1, 0.02], "x_point": [0.6, -0.1, 0.02], "y_point": [0.47, 0.05, 0.02]}' >"$tmp/points.json"
printf '{"origin": [0.42, -0.1, 0.02], "x_point": [0.6, -0.1, 0.02], "y_point": [0.5, -0.1, 0.02]}' >"$tmp/collinear.json"
printf '{"origin": [0.42, -0.1], "x_point": [0.6, -0.1, 0.02], "y_point": [0.47, 0.05, 0.02]}' >"$tmp/short.json"

check "calibrate container" "$bin" calibrate container --points "$tmp/points.json" --out "$tmp/container.json"
check "container.json has the frame" grep -q base_from_container "$tmp/container.json"
expect_fail "collinear points" calibrate container --points "$tmp/collinear.json" --out "$tmp/never.json"
expect_fail "short.json: field 'origin'" calibrate container --points "$tmp/short.json" --out "$tmp/never.json"
check "calibrate cell --out" "$bin" calibrate cell --out "$tmp/cell.json"
check "calibrate cell --check" "$bin" calibrate cell --check "$tmp/cell.json"
sed 's/"wall_clearance_mm": 3.0/"wall_clearance_mm": -1/' "$tmp/cell.json" >"$tmp/bad_cell.json"
expect_fail "bad_cell.json: field 'wall_clearance_mm' must be >= 0" calibrate cell --check "$tmp/bad_cell.json"
expect_fail "--fault: 'bogus'" fake-robot --fault bogus --secondary-port 0 --dashboard-port 0 --rtde-port 0
check "fake-robot runs and stops" "$bin" fake-robot --secondary-port 0 --dashboard-port 0 --rtde-port 0 --seconds 0.2
# Hand-eye: synthetic board captures with a known answer, calibrated from the folder.
check "calibrate hand-eye-demo" "$bin" calibrate hand-eye-demo --out "$tmp/he"
check "calibrate hand-eye" "$bin" calibrate hand-eye --captures "$tmp/he" \
  --intrinsics "$tmp/he/intrinsics.json" --out "$tmp/tool_from_camera.json"
check "hand-eye within 2 mm and 0.005 of the truth" /usr/bin/python3 -c '
import json, sys
a = json.load(open(sys.argv[1]))["tool_from_camera"]
b = json.load(open(sys.argv[2]))["tool_from_camera"]
rot = max(abs(a[i][j] - b[i][j]) for i in range(3) for j in range(3))
pos = max(abs(a[i][3] - b[i][3]) for i in range(3))
sys.exit(0 if rot < 0.005 and pos < 0.002 else 1)' "$tmp/tool_from_camera.json" "$tmp/he/tool_from_camera_truth.json"
expect_fail "no board captures" calibrate hand-eye --captures "$tmp" \
  --intrinsics "$tmp/he/intrinsics.json" --out "$tmp/never.json"
expect_fail "not equal" calibrate hand-eye-demo --out "$tmp/never_dir" --cols 6 --rows 6
if [ -e "$tmp/never.json" ] || ls "$tmp" | grep -q '\.tmp'; then
  fail=$((fail + 1)); echo "FAIL: a failed command left a file behind"
else
  pass=$((pass + 1))
fi
echo "robot cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
