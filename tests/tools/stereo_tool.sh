#!/usr/bin/env bash
# End-to-end tests of f6d-stereo (registered by tools/CMakeLists.txt).
#
#   stereo_tool.sh CASE BIN_DIR DATA_DIR WORK_DIR
#
# CASE: errors     bad input gives exit code 1 and a message naming the input (or 2 for usage)
#       middlebury venus through the tool, scored by f6d-eval-stereo against the ground truth
#       demo       the demo's fisheye pair and rig file: the tool's disparity is the demo's
#                  (the same StereoPipeline), and its cloud has the demo's points
#       ros        a real fisheye pair with the ROS camera_info pair: rectified, matched, cloud
#       synthetic  f6d-eval-synthetic --dump: its rectified pair through f6d-stereo, scored by
#                  f6d-eval-stereo against the dumped 16-bit ground truth, agrees with its own
#                  score
#       isa        F6D_ISA forces the instruction set: every one this CPU has gives the same
#                  disparity file as the default choice; an unknown one is an error
# Exit 0 pass, 1 fail, 77 skipped (data missing).
set -u
case_name=$1 bin=$2 data=$3 work=$4
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
fail() { echo "FAIL: $*"; exit 1; }

# expect CODE PATTERN CMD...: CMD exits with CODE and its stderr contains PATTERN.
expect() {
  local code=$1 pattern=$2
  shift 2
  "$@" >out.txt 2>err.txt
  local rc=$?
  [ "$rc" -eq "$code" ] || fail "'$*' exited $rc, expected $code; stderr: $(head -c 400 err.txt)"
  grep -q -- "$pattern" err.txt || fail "'$*': stderr lacks '$pattern': $(head -c 400 err.txt)"
  echo "ok: $* -> $rc: $(head -n 1 err.txt)"
}

# ply_vertices FILE: the vertex count of a PLY header.
ply_vertices() { head -c 4096 "$1" | tr -d '\0' | awk '/^element vertex/ { print $3; exit }'; }

S="$bin/f6d-stereo"
mb="$data/middlebury_v2/venus"
ros="$data/fisheye_stereo_ros/stereo"
case "$case_name" in
errors)
  printf 'P5\n4 4\n255\n' >truncated.pgm
  printf 'not: [a rig' >garbage.yaml
  printf 'f6d_rig: 1\nmodel: equidistant\nimage_size: [64, 48]\n' >incomplete.yaml
  cat >small_rig.yaml <<'RIG'
f6d_rig: 1
model: pinhole
image_size: [64, 48]
left: {fx: 50, fy: 50, cx: 31.5, cy: 23.5}
right: {fx: 50, fy: 50, cx: 31.5, cy: 23.5}
T_left_right:
  rotation: [1, 0, 0, 0, 1, 0, 0, 0, 1]
  translation: [0.2, 0, 0]
RIG
  expect 1 "missing_left.png" "$S" missing_left.png missing_right.png
  expect 1 "truncated.pgm" "$S" truncated.pgm truncated.pgm
  expect 2 "need LEFT and RIGHT" "$S" only_one.png
  expect 2 "unknown option" "$S" a.png b.png --bogus
  expect 2 "--paths" "$S" a.png b.png --paths 5
  expect 2 "--ply without a rig" "$S" a.png b.png --ply x.ply
  expect 2 "give one of" "$S" a.png b.png --rig a.yaml --opencv-rig b.yml
  expect 2 "ground-warp needs a rig" "$S" a.png b.png --ground-warp
  expect 2 "ground-warp: needs --matcher sgm" "$S" a.png b.png --rig a.yaml --ground-warp \
    --matcher zssd
  expect 2 "ground-prior: needs --ground-warp" "$S" a.png b.png --rig a.yaml --ground-prior 4
  expect 2 "ground-prior: expected an integer" "$S" a.png b.png --rig a.yaml --ground-prior x
  expect 2 "census-lens-step: expected a number" "$S" a.png b.png --rig a.yaml \
    --census-lens-step 0
  expect 2 "need a rig" "$S" a.png b.png --census-lens-step 0.65
  expect 2 "need --matcher sgm with --cost census" "$S" a.png b.png --rig a.yaml --ground-warp \
    --ground-prior 4 --cost census+gradient
  if [ -f "$mb/im2.png" ]; then
    expect 1 "differ in size" "$S" "$mb/im2.png" "$data/middlebury_v2/tsukuba/im6.png"
    expect 1 "garbage.yaml" "$S" "$mb/im2.png" "$mb/im6.png" --rig garbage.yaml
    expect 1 "missing key" "$S" "$mb/im2.png" "$mb/im6.png" --rig incomplete.yaml
    expect 1 "no_such_rig.yaml" "$S" "$mb/im2.png" "$mb/im6.png" --rig no_such_rig.yaml
    expect 1 "is for 64x48 images" "$S" "$mb/im2.png" "$mb/im6.png" --rig small_rig.yaml
    # basalt JSON through --rig: read (its image size is named), then refused for these images
    t265="$data/fisheye_calibrations/t265_kb4_calib.basalt.json"
    if [ -f "$t265" ]; then
      expect 1 "is for 848x800 images" "$S" "$mb/im2.png" "$mb/im6.png" --rig "$t265"
    fi
  fi
  ;;
middlebury)
  [ -f "$mb/im2.png" ] || { echo "skipped: $mb missing"; exit 77; }
  "$S" "$mb/im2.png" "$mb/im6.png" -o venus --preset accurate --dmax 32 --focal 400 \
    --baseline 0.16 || fail "f6d-stereo on venus"
  for f in venus.pfm venus.png venus.ply; do [ -s "$f" ] || fail "$f not written"; done
  n=$(ply_vertices venus.ply)
  [ "${n:-0}" -gt 100000 ] || fail "venus.ply has ${n:-no} vertices"
  "$bin/f6d-eval-stereo" venus.pfm --middlebury "$mb" --json >eval.txt || fail "f6d-eval-stereo"
  tail -n 1 eval.txt
  # bad-1 on non-occluded pixels against the ground truth (docs/stereo.md: 0.69 % with the
  # accurate preset).
  bad=$(tail -n 1 eval.txt | sed -n 's/.*"nonocc":{[^}]*"bad1":\([0-9.eE+-]*\).*/\1/p')
  [ -n "$bad" ] || fail "no nonocc bad1 in the JSON"
  awk -v b="$bad" 'BEGIN { exit !(b < 2.0) }' || fail "venus bad-1 $bad % >= 2 %"
  echo "ok: venus bad-1 (non-occluded) $bad %"
  # The other presets without a rig (measured 5.6 % fast, 3.0 % fisheye).
  for preset in fast fisheye; do
    "$S" "$mb/im2.png" "$mb/im6.png" -o "venus_$preset" --preset "$preset" --dmax 32 --quiet ||
      fail "f6d-stereo --preset $preset"
    "$bin/f6d-eval-stereo" "venus_$preset.pfm" --middlebury "$mb" --json >eval.txt ||
      fail "f6d-eval-stereo ($preset)"
    bad=$(tail -n 1 eval.txt | sed -n 's/.*"nonocc":{[^}]*"bad1":\([0-9.eE+-]*\).*/\1/p')
    awk -v b="${bad:-100}" 'BEGIN { exit !(b < 8.0) }' || fail "venus --preset $preset bad-1 $bad %"
    echo "ok: venus --preset $preset bad-1 (non-occluded) $bad %"
  done
  ;;
demo)
  "$bin/f6d-demo" --out demo --scale 0.5 --frames 0 >demo.txt || fail "f6d-demo"
  [ -s demo/rig.yaml ] || fail "the demo wrote no rig.yaml"
  "$S" demo/left.png demo/right.png --rig demo/rig.yaml -o tool --size 814x200 \
    --ply-frame vehicle || fail "f6d-stereo --rig"
  for f in tool.pfm tool.png tool_left.png tool_right.png tool_rectified.png tool.ply; do
    [ -s "$f" ] || fail "$f not written"
  done
  cmp tool.pfm demo/disparity_sgm.pfm || fail "the tool's disparity differs from the demo's"
  a=$(ply_vertices tool.ply) b=$(ply_vertices demo/cloud_sgm.ply)
  [ -n "$a" ] && [ "$a" = "$b" ] || fail "cloud sizes differ: tool $a, demo $b"
  echo "ok: disparity identical to the demo's, $a points"
  # Every preset combines with the rig; fisheye is the rig's default.
  for preset in fast accurate fisheye; do
    "$S" demo/left.png demo/right.png --rig demo/rig.yaml -o "rig_$preset" --size 814x200 \
      --preset "$preset" --quiet || fail "f6d-stereo --rig --preset $preset"
    for f in "rig_$preset.pfm" "rig_$preset.ply"; do [ -s "$f" ] || fail "$f not written"; done
    n=$(ply_vertices "rig_$preset.ply")
    [ "${n:-0}" -gt 50000 ] || fail "--preset $preset: ${n:-no} points of 162800"
    echo "ok: --rig --preset $preset, $n points"
  done
  cmp rig_fisheye.pfm tool.pfm || fail "--preset fisheye differs from the rig's default"
  if cmp -s rig_fast.pfm tool.pfm || cmp -s rig_accurate.pfm tool.pfm; then
    fail "a preset changed nothing"
  fi
  expect 2 "--preset: accurate, fast or fisheye" "$S" a.png b.png --rig a.yaml --preset bogus
  # Matching relative to the road: runs, writes everything, and changes the disparity.
  "$S" demo/left.png demo/right.png --rig demo/rig.yaml -o warp --size 814x200 --ground-warp \
    --no-ply || fail "f6d-stereo --ground-warp"
  [ -s warp.pfm ] || fail "warp.pfm not written"
  if cmp -s warp.pfm tool.pfm; then fail "--ground-warp changed nothing"; fi
  echo "ok: --ground-warp"
  "$S" demo/left.png demo/right.png --rig demo/rig.yaml -o prior --size 814x200 --ground-warp \
    --ground-prior 4 --census-lens-step 0.65 --no-ply || fail "f6d-stereo --ground-prior"
  [ -s prior.pfm ] || fail "prior.pfm not written"
  if cmp -s prior.pfm warp.pfm; then fail "--ground-prior changed nothing"; fi
  echo "ok: --ground-prior, --census-lens-step"
  # The road of each frame from a half-resolution first pass, and two frames in a row (cold and
  # warm times, one output set per frame).
  "$S" demo/left.png demo/right.png demo/left.png demo/right.png --rig demo/rig.yaml -o half \
    --size 814x200 --ground-warp --ground-prior 4 --census-lens-step 0.65 --ground-half \
    --no-ply >half.txt || fail "f6d-stereo --ground-half"
  for f in half_0000.pfm half_0001.pfm half_0000_confidence.pfm; do
    [ -s "$f" ] || fail "$f not written"
  done
  cmp half_0000.pfm half_0001.pfm || fail "the same pair twice gave two disparities"
  if cmp -s half_0000.pfm prior.pfm; then fail "--ground-half changed nothing"; fi
  grep -q "cold (first frame)" half.txt && grep -q "warm (median of the other 1)" half.txt ||
    fail "no cold / warm times: $(tail -n 2 half.txt)"
  expect 2 "ground-half: needs --ground-prior" "$S" a.png b.png --rig a.yaml --ground-warp \
    --ground-half
  expect 2 "has no partner" "$S" a.png b.png c.png
  echo "ok: --ground-half, two frames"
  ;;
ros)
  [ -f "$ros/left.yaml" ] || { echo "skipped: $ros missing"; exit 77; }
  "$S" "$ros/left-0000.png" "$ros/right-0000.png" --ros-info "$ros/left.yaml" "$ros/right.yaml" \
    -o ros --size 800x300 --hfov 160 --vfov 60 --min-distance 0.6 || fail "f6d-stereo --ros-info"
  for f in ros.pfm ros.png ros_rectified.png ros.ply; do [ -s "$f" ] || fail "$f not written"; done
  n=$(ply_vertices ros.ply)
  [ "${n:-0}" -gt 100000 ] || fail "ros.ply has ${n:-no} of 240000 possible vertices"
  echo "ok: $n points"
  ;;
synthetic)
  "$bin/f6d-eval-synthetic" --scale 0.5 --seeds 3 --times 0.8 --matchers sgm --quiet \
    --dump syn --json >syn.txt || fail "f6d-eval-synthetic"
  for f in syn_s3_t0_left.png syn_s3_t0_right.png syn_s3_t0_gt.png syn_s3_t0_sgm.png; do
    [ -s "$f" ] || fail "$f not written"
  done
  own=$(tail -n 1 syn.txt | sed -n 's/.*"sgm":{"bands":{"all":{[^}]*"bad1":\([0-9.eE+-]*\).*/\1/p')
  [ -n "$own" ] || fail "no SGM bad1 in the JSON"
  # The fisheye preset of the pipeline, on the dumped rectified pair.
  "$S" syn_s3_t0_left.png syn_s3_t0_right.png -o syn --cost census-cs --window 11x11 \
    --p1 16 --p2 190 --median --dmax 64 --quiet || fail "f6d-stereo on the dumped pair"
  expect 1 "gt-scale is required" "$bin/f6d-eval-stereo" syn.pfm --gt syn_s3_t0_gt.png
  "$bin/f6d-eval-stereo" syn.pfm --gt syn_s3_t0_gt.png --gt-scale 16 --border 0 --no-right all \
    --json >eval.txt || fail "f6d-eval-stereo on the 16-bit ground truth"
  bad=$(tail -n 1 eval.txt | sed -n 's/.*"nonocc":{[^}]*"bad1":\([0-9.eE+-]*\).*/\1/p')
  [ -n "$bad" ] || fail "no nonocc bad1 in the JSON"
  # Same matcher, same pair; the two tools score slightly different pixel sets (the dump has
  # no right-image mask) and fixed versus per-column disparity ranges: within 3 points.
  awk -v a="$own" -v b="$bad" 'BEGIN { d = 100 * a - b; exit !(d < 3 && d > -3) }' ||
    fail "f6d-eval-stereo says bad-1 $bad %, f6d-eval-synthetic $own"
  echo "ok: bad-1 $bad % (f6d-eval-synthetic: $own)"
  # Road-slanted windows and the accurate SGM with hole filling on the same frame, against
  # the same ground truth: both fewer bad pixels (measured 0.152 -> 0.140 and 0.071).
  bad1() { tail -n 1 "$1" | sed -n 's/.*"sgm":{"bands":{"all":{[^}]*"bad1":\([0-9.eE+-]*\).*/\1/p'; }
  "$bin/f6d-eval-synthetic" --scale 0.5 --seeds 3 --times 0.8 --matchers sgm --quiet \
    --ground-shear --json >shear.txt || fail "f6d-eval-synthetic --ground-shear"
  "$bin/f6d-eval-synthetic" --scale 0.5 --seeds 3 --times 0.8 --matchers sgm --quiet \
    --params accurate --sgm-fill --json >acc.txt || fail "f6d-eval-synthetic --params accurate"
  "$bin/f6d-eval-synthetic" --scale 0.5 --seeds 3 --times 0.8 --matchers sgm --quiet \
    --ground-warp --json >warp.txt || fail "f6d-eval-synthetic --ground-warp"
  warp=$(bad1 warp.txt)
  [ -n "$warp" ] || fail "no SGM bad1 in the JSON of --ground-warp"
  awk -v a="$own" -v w="$warp" 'BEGIN { exit !(w < a - 0.03) }' ||
    fail "bad-1: census $own, --ground-warp $warp (expected at least 3 points fewer)"
  echo "ok: bad-1 census $own, relative to the road $warp"
  shear=$(bad1 shear.txt) acc=$(bad1 acc.txt)
  [ -n "$shear" ] && [ -n "$acc" ] || fail "no SGM bad1 in the JSON of --ground-shear / accurate"
  awk -v a="$own" -v s="$shear" -v c="$acc" 'BEGIN { exit !(s < a && c < a) }' ||
    fail "bad-1: census $own, --ground-shear $shear, accurate filled $acc"
  expect 2 "ground-shear: needs the census SGM" "$bin/f6d-eval-synthetic" --params accurate \
    --ground-shear
  # The road plane fitted per frame and favoured, census rows at the lens's resolution: fewer
  # bad pixels again (measured 0.092 -> 0.060).
  "$bin/f6d-eval-synthetic" --scale 0.5 --seeds 3 --times 0.8 --matchers sgm --quiet \
    --ground-warp --ground-prior 4 --census-lens-step 0.65 --json >prior.txt ||
    fail "f6d-eval-synthetic --ground-prior"
  prior=$(bad1 prior.txt)
  [ -n "$prior" ] || fail "no SGM bad1 in the JSON of --ground-prior"
  awk -v w="$warp" -v p="$prior" 'BEGIN { exit !(p < w - 0.015) }' ||
    fail "bad-1: --ground-warp $warp, with --ground-prior $prior (expected 1.5 points fewer)"
  echo "ok: bad-1 relative to the road $warp, with the fitted road favoured $prior"
  expect 2 "ground-prior: needs --ground-warp" "$bin/f6d-eval-synthetic" --ground-prior 4
  expect 2 "need the census SGM" "$bin/f6d-eval-synthetic" --params accurate --ground-warp \
    --ground-prior 4
  expect 2 "ground-prior: an integer" "$bin/f6d-eval-synthetic" --ground-warp --ground-prior 0.5
  expect 2 "fill-mismatch: median or similar" "$bin/f6d-eval-synthetic" --fill-mismatch bogus
  expect 2 "fill-mismatch: median or similar" "$S" a.png b.png --fill-mismatch bogus
  echo "ok: bad-1 census $own, road-slanted windows $shear, accurate filled $acc"
  ;;
isa)
  [ -f "$mb/im2.png" ] || { echo "skipped: $mb missing"; exit 77; }
  F6D_ISA=avx1024 expect 1 "F6D_ISA" "$S" "$mb/im2.png" "$mb/im6.png" -o bogus --dmax 32
  "$S" "$mb/im2.png" "$mb/im6.png" -o default --dmax 32 >/dev/null || fail "default run"
  for isa in scalar sse2 avx2 avx512; do
    if ! F6D_ISA=$isa "$S" "$mb/im2.png" "$mb/im6.png" -o "$isa" --dmax 32 >/dev/null 2>err.txt; then
      grep -q "does not support" err.txt || fail "F6D_ISA=$isa: $(head -c 300 err.txt)"
      echo "ok: $isa not supported by this CPU: $(head -n 1 err.txt)"
      continue
    fi
    cmp -s default.pfm "$isa.pfm" || fail "F6D_ISA=$isa gives a different disparity"
    echo "ok: F6D_ISA=$isa bit-identical to the default choice"
  done
  ;;
*)
  fail "unknown case '$case_name'"
  ;;
esac
echo PASS
