#!/usr/bin/env bash
# Times the per-frame stereo kernels of a default build (no -march: the kernels are chosen at
# run time for the CPU) against a -march=native build, back to back on the same machine:
# f6d-isa-speed from build/release and build/native, alternately, ROUNDS times each, then the
# median of each figure and the ratio default / native.
#
# Usage: scripts/compare_native.sh [ROUNDS] [THREADS]     (defaults 3 and 2)
# Builds the two f6d-isa-speed executables first (cmake presets release and native).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
threads=${2:-2}
for preset in release native; do
  cmake --preset "$preset" >/dev/null
  cmake --build "build/$preset" -j"$(nproc)" --target f6d-isa-speed >/dev/null
done
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for ((i = 0; i < rounds; ++i)); do
  for preset in release native; do
    "build/$preset/bin/f6d-isa-speed" --threads "$threads" --json | tail -1 >>"$out/$preset.jsonl"
  done
done
python3 - "$out" <<'PY'
import json, statistics, sys
d = sys.argv[1]
runs = {p: [json.loads(l) for l in open(f"{d}/{p}.jsonl")] for p in ("release", "native")}
print("default build flags:", runs["release"][0]["flags"])
print("native build flags: ", runs["native"][0]["flags"])
print("isa: default %s, native %s; threads %d; %d rounds each, alternating" % (
    runs["release"][0]["isa"], runs["native"][0]["isa"], runs["release"][0]["threads"],
    len(runs["release"])))
print("%-12s %12s %12s %10s" % ("figure", "default ms", "native ms", "ratio"))
for k, name in (("sgm8_ms", "SGM-8"), ("sgm16_ms", "SGM-16"), ("remap_ms", "remap"),
                ("zssd_ms", "dense ZSSD")):
    a = statistics.median(r[k] for r in runs["release"])
    b = statistics.median(r[k] for r in runs["native"])
    print("%-12s %12.3f %12.3f %10.3f" % (name, a, b, a / b))
PY
