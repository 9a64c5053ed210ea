#!/bin/bash
# Regression suite: the three standard scenes at reduced resolution, both noise models, through
# synth -> run -> eval, then `cmx report --check tests/regression_thresholds.json` (exit 1 and a
# table of what regressed when a threshold is missed).
#   scripts/regression.sh [BUILD_DIR (default build)] [OUT (default build/regression)]
# Environment: CMX_REGRESSION_SCALE (image_scale, default 0.5: 320x240, as the results table), CMX_THREADS (default 2).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
out="${2:-$build/regression}"
cmx="$build/cmx"
scale="${CMX_REGRESSION_SCALE:-0.5}"
threads="${CMX_THREADS:-2}"
[ -x "$cmx" ] || { echo "regression: $cmx not built" >&2; exit 2; }
mkdir -p "$out"
for scene in drawer_open door_open pitcher_flip; do
  for noise in none kinect; do
    cell="$out/${scene}_${noise}"
    mkdir -p "$cell"
    "$cmx" -q synth "$root/scenes/$scene.json" --out "$cell/seq" --threads "$threads" \
      --set scene.image_scale="$scale" --set scene.noise="$noise"
    "$cmx" -q run "$cell/seq" --out "$cell/run" --threads "$threads" || echo "regression: cmx run failed on $scene/$noise" >&2
    [ -f "$cell/run/result.json" ] && "$cmx" -q eval "$cell/seq" "$cell/run" > /dev/null
  done
done
"$cmx" -q report "$out" --out "$out/report" --no-plots --check "$root/tests/regression_thresholds.json" > "$out/report.txt" || {
  sed -n '/regression check/,$p' "$out/report.txt"
  exit 1
}
sed -n '/regression check/,$p' "$out/report.txt"
