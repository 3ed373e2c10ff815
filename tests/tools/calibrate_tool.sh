#!/usr/bin/env bash
# End-to-end test of f6d-calibrate (registered by tools/CMakeLists.txt).
#
#   calibrate_tool.sh BIN_DIR DATA_DIR WORK_DIR
#
# Bad input gives exit code 1 (or 2 for usage) and a message naming the input; on the real ROS
# fisheye rig (skipped, exit 77, without the data) the stereo calibration finds the boards,
# writes the rig file, the report, the ROS and OpenCV exports and the pictures, and its RMS lies
# below OpenCV's 1.383 px on the same images. Exit 0 pass, 1 fail.
set -u
bin=$1 data=$2 work=$3
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
fail() { echo "FAIL: $*"; exit 1; }
expect() {
  local code=$1 pattern=$2
  shift 2
  "$@" >out.txt 2>err.txt
  local rc=$?
  [ "$rc" -eq "$code" ] || fail "'$*' exited $rc, expected $code; stderr: $(head -c 400 err.txt)"
  grep -q -- "$pattern" err.txt || fail "'$*': stderr lacks '$pattern': $(head -c 400 err.txt)"
  echo "ok: $* -> $rc: $(head -n 1 err.txt)"
}
cal="$bin/f6d-calibrate"
expect 2 "board is required" "$cal" --images 'x*.png' --square 1 --model kb4 --out o.yaml
expect 2 "one of equidistant" "$cal" --images 'x*.png' --board 8x6 --square 1 --model foo --out o.yaml
expect 2 "kb4 only" "$cal" --left a --right b --board 8x6 --square 1 --model ds --out o.yaml --ros r
expect 1 "matches no file" "$cal" --images 'nothing_here_*.png' --board 8x6 --square 1 --model kb4 --out o.yaml
# A blank image: no board anywhere, the message names the board size.
"$bin/f6d-demo" --out demo --scale 0.25 --frames 0 --supersampling 1 >demo.txt 2>&1 ||
  fail "f6d-demo: $(tail -n 3 demo.txt)"
expect 1 "no 8x6 board" "$cal" --images 'demo/left.png' --board 8x6 --square 1 --model kb4 --out o.yaml --quiet
[ ! -e o.yaml ] || fail "o.yaml written after an error"

ros="$data/fisheye_stereo_ros/stereo"
if [ ! -d "$ros" ]; then echo "SKIPPED: $ros not found"; exit 77; fi
mkdir -p few && for k in 00 01 02; do cp "$ros/left-00$k.png" few/; done
cp "$ros/right-0000.png" few/
expect 1 "pairs need equal lists" "$cal" --left 'few/left-*.png' --right 'few/right-*.png' --board 8x6 --square 1 --model kb4 --out o.yaml
"$cal" --left "$ros/left-*.png" --right "$ros/right-*.png" --board 8x6 --square 1 --model kb4 \
  --out rig.yaml --report report.json --pictures pics --ros ros --opencv opencv.yaml --quiet \
  >run.txt 2>&1 || fail "f6d-calibrate: $(tail -n 5 run.txt)"
for f in rig.yaml report.json ros/left.yaml ros/right.yaml opencv.yaml pics/residuals_left.png \
  pics/coverage_left.png pics/uncertainty_left.png; do
  [ -s "$f" ] || fail "missing $f"
done
rms=$(sed -n 's/^RMS \([0-9.]*\) px.*/\1/p' run.txt)
[ -n "$rms" ] || fail "no RMS line: $(head -n 3 run.txt)"
awk -v r="$rms" 'BEGIN { exit !(r < 1.383) }' || fail "stereo RMS $rms px is not below OpenCV's 1.383"
grep -q "left 46 of 46, right 4[56] of 46" run.txt || fail "boards: $(head -n 1 run.txt)"
grep -q '"rms_px"' report.json || fail "report lacks rms_px"
grep -q "calibration:" rig.yaml || fail "rig.yaml lacks its calibration block"
echo "ok: ROS rig: $(head -n 2 run.txt | tr '\n' ' ')"
