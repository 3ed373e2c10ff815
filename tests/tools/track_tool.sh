#!/usr/bin/env bash
# End-to-end test of f6d-track (registered by tools/CMakeLists.txt).
#
#   track_tool.sh BIN_DIR WORK_DIR
#
# The demo writes a fisheye pair and its rig file (half size); f6d-track runs over a short
# sequence of it and writes objects.json, feature CSVs and pictures; bad input gives exit code 1
# (or 2 for usage) and a message naming the input. Exit 0 pass, 1 fail.
set -u
bin=$1 work=$2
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

"$bin/f6d-demo" --out demo --scale 0.5 --frames 0 --supersampling 1 >demo.txt 2>&1 ||
  fail "f6d-demo: $(tail -n 3 demo.txt)"
mkdir -p seq
for k in 0 1 2; do
  cp demo/left.png "seq/left_00$k.png" && cp demo/right.png "seq/right_00$k.png" || fail copy
done
printf '0.0\n0.04\n0.08\n' >times.txt
printf '9 0\n9 0\n9 0\n' >odo.txt

"$bin/f6d-track" --rig demo/rig.yaml --left 'seq/left_*.png' --right 'seq/right_*.png' \
  --times times.txt --odometry odo.txt --out out >run.txt 2>&1 || fail "f6d-track: $(tail -n 3 run.txt)"
for f in objects.json features_000000.csv features_000002.csv frame_000002.png birdseye_000002.png; do
  [ -s "out/$f" ] || fail "missing out/$f"
done
grep -q '"index": 2' out/objects.json || fail "objects.json lacks frame 2"
[ "$(wc -l <out/features_000002.csv)" -gt 10 ] || fail "too few features in frame 2"
echo "ok: f6d-track over 3 frames: $(tail -n 1 run.txt)"

expect 2 "give exactly one of --fps and --times" \
  "$bin/f6d-track" --rig demo/rig.yaml --left 'seq/left_*.png' --right 'seq/right_*.png' --out o2
expect 1 "matches no file" \
  "$bin/f6d-track" --rig demo/rig.yaml --left 'nothing_*.png' --right 'seq/right_*.png' --fps 25 --out o2
expect 1 "matches 3 images but --right 1" \
  "$bin/f6d-track" --rig demo/rig.yaml --left 'seq/left_*.png' --right 'seq/right_000.png' --fps 25 --out o2
printf '0.0\n0.04\n' >short.txt
expect 1 "has 2 time stamps for 3 frames" \
  "$bin/f6d-track" --rig demo/rig.yaml --left 'seq/left_*.png' --right 'seq/right_*.png' --times short.txt --out o2
printf '9 0\nnan 0\n9 0\n' >nan.txt
expect 1 "not a finite number" \
  "$bin/f6d-track" --rig demo/rig.yaml --left 'seq/left_*.png' --right 'seq/right_*.png' --fps 25 --odometry nan.txt --out o2
cp demo/left.png seq/left_002.png && head -c 100 demo/left.png >seq/right_002.png
expect 1 "right_002.png" \
  "$bin/f6d-track" --rig demo/rig.yaml --left 'seq/left_*.png' --right 'seq/right_*.png' --fps 25 --out o2
echo "all f6d-track cases passed"
