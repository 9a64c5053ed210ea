#!/usr/bin/env bash
# The folder picture, checked: each folder may include only the folders below it (docs/architecture.md).
#   scripts/check_layering.sh [ROOT]   (ctest runs it as Layering.IncludesFollowTheStagePicture)
# Prints every upward or sideways include and exits 1 if there is one.
set -euo pipefail
root=${1:-"$(cd "$(dirname "$0")/.." && pwd)"}
declare -A allowed=(
  [src/core]="core"
  [src/registration]="core registration"
  [src/segmentation]="core segmentation"
  [src/contact]="core contact"
  [src/motion]="core registration segmentation motion"
  [src/robot]="core robot"
  [src/interaction]="core segmentation contact motion interaction"
  [src/pipeline]="core registration segmentation contact motion interaction robot"
  [src/render]="core render"
  [synth]="core synth"
  [eval]="core robot eval"
)
bad=0
for folder in "${!allowed[@]}"; do
  if [ "$folder" = src/pipeline ]; then files=("$root"/src/pipeline.*); else files=("$root/$folder"/*.h "$root/$folder"/*.cpp); fi
  for f in "${files[@]}"; do
    [ -f "$f" ] || continue
    while IFS= read -r dep; do
      ok=0
      for a in ${allowed[$folder]}; do [ "$dep" = "$a" ] && ok=1; done
      if [ $ok = 0 ]; then
        echo "layering: ${f#"$root"/} includes $dep/ (allowed: ${allowed[$folder]})"
        bad=1
      fi
    done < <(sed -n 's/^#include "\([a-z_]*\)\/[^"]*".*/\1/p' "$f" | sort -u)
  done
done
[ $bad = 0 ] && echo "layering: every include follows the stage picture"
exit $bad
