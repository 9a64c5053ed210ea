#!/usr/bin/env bash
# Regenerates the committed results table reports/standard.{md,csv,json} (+ plots): the three
# standard scenes x {none, kinect} x seeds 1..3 through synth -> run -> eval -> report.
#   scripts/results_table.sh [BUILD_DIR (default build)] [WORK (default build/results)]
# Environment: CMX_SCALE (scene.image_scale, default 0.5), CMX_FPS (default 30, the scenes' own), CMX_THREADS (2).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
work="${2:-$build/results}"
cmx="$build/cmx"
scale="${CMX_SCALE:-0.5}"
fps="${CMX_FPS:-30}"
threads="${CMX_THREADS:-2}"
rm -rf "$work" && mkdir -p "$work"
for scene in drawer_open door_open pitcher_flip; do
  # The same motion at a lower frame rate: frames scale with fps (scenes are 30 fps).
  frames=$(python3 -c "import json;print(round(json.load(open('$root/scenes/$scene.json'))['frames']*$fps/30))")
  for noise in none kinect; do
    for seed in 1 2 3; do
      cell="$work/${scene}_${noise}_s${seed}"
      echo "== $scene noise=$noise seed=$seed" >&2
      "$cmx" -q synth "$root/scenes/$scene.json" --out "$cell/seq" --threads "$threads" \
        --set scene.image_scale="$scale" --set scene.fps="$fps" --set scene.frames="$frames" \
        --set scene.noise="$noise" --set scene.seed="$seed"
      "$cmx" -q run "$cell/seq" --out "$cell/run" --threads "$threads" --set run.seed="$seed"
      "$cmx" -q eval "$cell/seq" "$cell/run" >/dev/null
    done
  done
done
"$cmx" report "$work" --out "$root/reports" --name standard
