#!/usr/bin/env bash
# Leave-one-out cross-validation of a matcher preset's parameters over every rectified set
# with ground truth in the data folder: the six Middlebury 2001 scenes (bad-1 non-occluded)
# and extra_stereo (three FlyingThings3D pairs, the TartanAir pair; bad-1 of all known
# pixels), unmatched pixels counted as errors, 10 px border.
#
#   scripts/cv_stereo.sh [BIN_DIR] [DATA_DIR] [PRESET]
#
# BIN_DIR defaults to build/release/bin, DATA_DIR to ../shared/data, PRESET to accurate.
# Candidates: the preset itself and one parameter changed at a time (P1, P2, uniqueness,
# left-right tolerance). For every scene and candidate the bad-1 figure; then
#   fitted:  the candidate with the lowest mean over all scenes, and that mean;
#   LOO:     for each scene, the candidate with the lowest mean over the other scenes, scored
#            on the held-out scene; the mean of those held-out figures.
# The gap LOO - fitted says how much of the fitted figure is tuning to these scenes.
set -eu
bin=${1:-build/release/bin}
data=${2:-../shared/data}
preset=${3:-accurate}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

candidates=(
  ""
  "--p1 6" "--p1 14"
  "--p2 80" "--p2 160"
  "--uniqueness 5" "--uniqueness 15"
  "--lr 1"
)

# scene name, left, right, f6d-stereo range, f6d-eval-stereo ground-truth options
scenes=()
for s in tsukuba venus barn2 bull poster sawtooth; do
  d="$data/middlebury_v2/$s"
  [ -f "$d/im2.png" ] && scenes+=("mb_$s|$d/im2.png|$d/im6.png|--dmax 64|--middlebury $d")
done
ft="$data/extra_stereo/flyingthings3d"
for n in 0006 0007 0008; do
  [ -f "$ft/left_$n.png" ] &&
    scenes+=("ft_$n|$ft/left_$n.png|$ft/right_$n.png|--dmax 128|--gt $ft/disp_left_$n.pfm --no-right all")
done
ta="$data/extra_stereo/tartanair_oldtown"
[ -f "$ta/left.png" ] &&
  scenes+=("tartan|$ta/left.png|$ta/right.png|--dmax 128|--gt $ta/disp_left_256.png --gt-scale 256 --no-right all")
[ ${#scenes[@]} -gt 2 ] || { echo "cv_stereo: fewer than three scenes under $data"; exit 77; }

echo "preset $preset, ${#scenes[@]} scenes, ${#candidates[@]} candidates; bad-1 % (unmatched = bad)"
table="$work/table.txt"
: >"$table"
for ci in "${!candidates[@]}"; do
  for sc in "${scenes[@]}"; do
    IFS='|' read -r name l r range gt <<<"$sc"
    # shellcheck disable=SC2086
    "$bin/f6d-stereo" "$l" "$r" -o "$work/d" --preset "$preset" $range ${candidates[$ci]} \
      --quiet
    # shellcheck disable=SC2086
    bad=$("$bin/f6d-eval-stereo" "$work/d.pfm" $gt --json | tail -n 1 |
      sed -n 's/.*"nonocc":{[^}]*"bad1":\([0-9.eE+-]*\).*/\1/p')
    echo "$ci $name $bad" >>"$table"
    printf '  %-18s %-10s %6.2f\n' "${candidates[$ci]:-(preset)}" "$name" "$bad"
  done
done

awk -v n="${#candidates[@]}" '
  { bad[$1, $2] = $3; if (!($2 in seen)) { seen[$2] = 1; names[++ns] = $2 } }
  END {
    best = -1
    for (c = 0; c < n; ++c) {
      s = 0; for (i = 1; i <= ns; ++i) s += bad[c, names[i]]
      mean[c] = s / ns
      if (best < 0 || mean[c] < mean[best]) best = c
    }
    printf "fitted: candidate %d, mean bad-1 %.2f %% over %d scenes\n", best, mean[best], ns
    loo = 0
    for (i = 1; i <= ns; ++i) {
      pick = -1
      for (c = 0; c < n; ++c) {
        s = 0; for (j = 1; j <= ns; ++j) if (j != i) s += bad[c, names[j]]
        if (pick < 0 || s < other) { pick = c; other = s }
      }
      printf "  held out %-10s: candidate %d chosen on the others, bad-1 %.2f %% (fitted %.2f %%)\n",
             names[i], pick, bad[pick, names[i]], bad[best, names[i]]
      loo += bad[pick, names[i]]
    }
    printf "LOO: mean held-out bad-1 %.2f %% (fitted %.2f %%, gap %+.2f points)\n",
           loo / ns, mean[best], loo / ns - mean[best]
  }' "$table"
