#!/usr/bin/env bash
# Regenerates a committed results table reports/<NAME>.{md,csv,json} (+ plots): the three
# standard scenes, noise-free and with Kinect noise for seeds 1..5, through synth -> run -> eval
# -> report, at the camera's native 640x480 by default.
#   scripts/results_table.sh [BUILD_DIR (default build)] [WORK (default BUILD_DIR/results)]
# Environment: CMX_SCENES (scene files below scenes/ without .json, default the three standard
# ones), CMX_SCALE (scene.image_scale, default 1: 640x480), CMX_FPS (default 30, the scenes'
# own), CMX_SEEDS (kinect seeds, default "1 2 3 4 5"; "" = noise-free only), CMX_THREADS (2),
# CMX_NAME (default standard), CMX_PLOTS (1; 0 = tables only), CMX_RUN_SET (extra arguments of
# every `cmx run`, e.g. "--set frames.depth_filter_radius=0"). Run from anywhere; the report
# names the runs relative to WORK.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
work="${2:-$build/results}"
cmx="$build/cmx"
scale="${CMX_SCALE:-1}"
fps="${CMX_FPS:-30}"
seeds="${CMX_SEEDS-1 2 3 4 5}"
threads="${CMX_THREADS:-2}"
name="${CMX_NAME:-standard}"
scenes="${CMX_SCENES:-drawer_open door_open pitcher_flip}"
run_set="${CMX_RUN_SET:-}"
plots=""
[ "${CMX_PLOTS:-1}" = 0 ] && plots="--no-plots"
rm -rf "$work" && mkdir -p "$work"
work="$(cd "$work" && pwd)"
for scene in $scenes; do
  # The same motion at a lower frame rate: frames scale with fps (scenes are 30 fps).
  frames=$(python3 -c "import json;print(round(json.load(open('$root/scenes/$scene.json'))['frames']*$fps/30))")
  # Noise-free runs do not depend on the seed: one of them.
  for cell in none:1 $(for s in $seeds; do echo "kinect:$s"; done); do
    noise="${cell%%:*}"
    seed="${cell##*:}"
    dir="$work/$(basename "$scene")_${noise}_s${seed}"
    echo "== $scene noise=$noise seed=$seed" >&2
    "$cmx" -q synth "$root/scenes/$scene.json" --out "$dir/seq" --threads "$threads" \
      --set scene.image_scale="$scale" --set scene.fps="$fps" --set scene.frames="$frames" \
      --set scene.noise="$noise" --set scene.seed="$seed"
    # shellcheck disable=SC2086  # CMX_RUN_SET is a list of arguments
    "$cmx" -q run "$dir/seq" --out "$dir/run" --threads "$threads" --set run.seed="$seed" $run_set
    "$cmx" -q eval "$dir/seq" "$dir/run" >/dev/null
  done
done
# The report's command line is written into the tables: relative paths only.
cd "$work/.."
"$cmx" report "$(basename "$work")" --out "$root/reports" --name "$name" $plots \
  --set report.command="CMX_SCENES='$scenes' CMX_SCALE=$scale CMX_FPS=$fps CMX_SEEDS='$seeds'${run_set:+ CMX_RUN_SET='$run_set'} scripts/results_table.sh BUILD WORK"
