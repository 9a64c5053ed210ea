#!/usr/bin/env bash
# Accuracy against inter-frame motion: the three standard scenes sampled at lower frame rates
# (the same motion in fewer frames: 2x and 3x the motion per frame at 15 and 10 fps), tracked
# in the paper's mode, with the optical-flow pairs (tracker.flow_pairs) and coarse to fine
# (tracker.coarse_spacing=0.03), through synth -> run -> eval, merged by `cmx report` into
# reports/motion.{md,csv,json}.
#   scripts/motion_table.sh [BUILD_DIR (default build)] [WORK (default build/motion)]
# Environment: CMX_SCALE (scene.image_scale, default 1: 640x480), CMX_FPS_LIST ("30 15 10"),
# CMX_NOISES ("none kinect"), CMX_SEEDS ("1"), CMX_MODES ("paper flow coarse"), CMX_THREADS (2),
# CMX_REPORT (reports; "" = none).
# A run's folder says its mode and rate: WORK/<mode>/fps<N>/<scene>_<noise>_s<seed>/run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
work="${2:-$build/motion}"
cmx="$build/cmx"
scale="${CMX_SCALE:-1}"
threads="${CMX_THREADS:-2}"
report="${CMX_REPORT-$root/reports}"
[ -x "$cmx" ] || { echo "motion_table: $cmx not built" >&2; exit 2; }
modes="${CMX_MODES:-paper flow coarse}"
mode_args() {
  case "$1" in
    paper) ;;
    flow) echo "--set tracker.flow_pairs=true" ;;
    coarse) echo "--set tracker.coarse_spacing=0.03" ;;
    *) echo "motion_table: unknown mode $1" >&2; exit 2 ;;
  esac
}
for mode in $modes; do mode_args "$mode" > /dev/null; done
rm -rf "$work" && mkdir -p "$work"
for fps in ${CMX_FPS_LIST:-30 15 10}; do
  for scene in drawer_open door_open pitcher_flip; do
    frames=$(python3 -c "import json;print(round(json.load(open('$root/scenes/$scene.json'))['frames']*$fps/30))")
    for noise in ${CMX_NOISES:-none kinect}; do
      for seed in ${CMX_SEEDS:-1}; do
        name="${scene}_${noise}_s${seed}"
        seq="$work/seq/fps$fps/$name"
        echo "== $scene noise=$noise seed=$seed fps=$fps" >&2
        "$cmx" -q synth "$root/scenes/$scene.json" --out "$seq" --threads "$threads" \
          --set scene.image_scale="$scale" --set scene.fps="$fps" --set scene.frames="$frames" \
          --set scene.noise="$noise" --set scene.seed="$seed"
        for mode in $modes; do
          cell="$work/$mode/fps$fps/$name"
          mkdir -p "$cell"
          # shellcheck disable=SC2046  # the mode's --set words
          "$cmx" -q run "$seq" --out "$cell/run" --threads "$threads" --set run.seed="$seed" \
            $(mode_args "$mode") || echo "motion_table: cmx run failed on $cell" >&2
          [ -f "$cell/run/result.json" ] && "$cmx" -q eval "$seq" "$cell/run" > /dev/null
        done
      done
    done
  done
done
if [ -n "$report" ]; then
  dirs=()
  for mode in $modes; do dirs+=("$work/$mode"); done
  "$cmx" report "${dirs[@]}" --out "$report" --name motion
fi
