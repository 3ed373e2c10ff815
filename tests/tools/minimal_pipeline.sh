#!/usr/bin/env bash
# End-to-end test of examples/minimal_pipeline.cpp (registered by examples/CMakeLists.txt).
#
#   minimal_pipeline.sh BIN_DIR WORK_DIR
#
# f6d-demo writes a fisheye pair and its rig file (left.png, right.png, rig.yaml);
# f6d-minimal-pipeline turns them into a disparity picture and a PLY cloud with points.
# Exit 0 pass, 1 fail.
set -u
bin=$1 work=$2
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
fail() { echo "FAIL: $*"; exit 1; }

"$bin/f6d-demo" --out demo --scale 0.5 --frames 0 >demo.txt || fail "f6d-demo"
"$bin/f6d-minimal-pipeline" demo/left.png demo/right.png demo/rig.yaml out >out.txt ||
  fail "f6d-minimal-pipeline: $(cat out.txt)"
for f in out/disparity.png out/cloud.ply; do
  [ -s "$f" ] || fail "$f not written or empty"
done
n=$(head -c 4096 out/cloud.ply | tr -d '\0' | awk '/^element vertex/ { print $3; exit }')
[ -n "$n" ] && [ "$n" -gt 0 ] || fail "out/cloud.ply has no points"
echo "ok: disparity.png and cloud.ply ($n points): $(cat out.txt)"

# Usage errors: exit code 2; unreadable input: exit code 1 naming the file.
"$bin/f6d-minimal-pipeline" demo/left.png >/dev/null 2>&1
[ $? -eq 2 ] || fail "a missing argument does not give exit code 2"
"$bin/f6d-minimal-pipeline" missing.png demo/right.png demo/rig.yaml out2 2>err.txt
[ $? -eq 1 ] && grep -q missing.png err.txt || fail "a missing image is not reported"
echo "ok: usage and input errors"
