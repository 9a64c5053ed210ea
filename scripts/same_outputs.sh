#!/usr/bin/env bash
# The refactor check: two builds of cmx on a fixed set of runs must give byte-identical outputs.
# The set: the three standard scenes at 320x240 noise-free and kinect seed 1, and the drawer at
# 640x480. Per cell, both builds synthesize (the sequences are compared file by file) and both run
# on A's sequence with --threads 1; then trajectories.npy, labels.npy, contact_*.txt,
# object_*_poses.txt, object_*_cluster.npy and the robot outputs (robot*.json, grasp_*, waypoints_*,
# action_graph_*) are compared with cmp.
#   scripts/same_outputs.sh CMX_A CMX_B [WORK (default: a new temporary folder)]
# Prints one line per cell and exits 1 when any file differs.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: same_outputs.sh CMX_A CMX_B [WORK]" >&2; exit 2; }
a=$1
b=$2
work=${3:-$(mktemp -d)}
root="$(cd "$(dirname "$0")/.." && pwd)"
for x in "$a" "$b"; do [ -x "$x" ] || { echo "same_outputs: $x is not an executable" >&2; exit 2; }; done
mkdir -p "$work"
cells=("drawer_open none 0.5" "door_open none 0.5" "pitcher_flip none 0.5"
       "drawer_open kinect 0.5" "door_open kinect 0.5" "pitcher_flip kinect 0.5" "drawer_open none 1")
differ=0
for cell in "${cells[@]}"; do
  read -r scene noise scale <<<"$cell"
  name="${scene}_${noise}_x${scale}"
  d="$work/$name"
  rm -rf "$d" && mkdir -p "$d"
  for side in a b; do
    bin=$a
    [ "$side" = b ] && bin=$b
    "$bin" -q synth "$root/scenes/$scene.json" --out "$d/$side/seq" --threads 2 \
      --set scene.image_scale="$scale" --set scene.noise="$noise" --set scene.seed=1
    "$bin" -q run "$d/a/seq" --out "$d/$side/run" --threads 1 --set run.seed=1 || echo "same_outputs: $side run failed on $name" >&2
  done
  bad=()
  # The sequences, every file but the output marker (which an older build does not write).
  while IFS= read -r f; do
    cmp -s "$d/a/seq/$f" "$d/b/seq/$f" || bad+=("seq/$f")
  done < <(cd "$d/a/seq" && find . -type f ! -name .cmx-output | sort)
  # Files only B writes (a newer build may add ground truth) are listed, not failed.
  extra=$(comm -13 <(cd "$d/a/seq" && find . -type f ! -name .cmx-output | sort) \
                   <(cd "$d/b/seq" && find . -type f ! -name .cmx-output | sort) | wc -l)
  ((extra == 0)) || echo "$name: B writes $extra sequence files A does not" >&2
  # The run's results (result.json and model.ply carry times and the commit).
  n=0
  for f in $(cd "$d/a/run" 2>/dev/null && ls trajectories.npy labels.npy contact_*.txt object_*_poses.txt object_*_cluster.npy robot*.json grasp_* waypoints_* action_graph_* 2>/dev/null); do
    n=$((n + 1))
    cmp -s "$d/a/run/$f" "$d/b/run/$f" || bad+=("run/$f")
  done
  if ((${#bad[@]})); then
    differ=1
    echo "$name: DIFFERENT: ${bad[*]}"
  else
    echo "$name: same ($n run files, $(cd "$d/a/seq" && find . -type f ! -name .cmx-output | wc -l) sequence files)"
  fi
done
exit "$differ"
