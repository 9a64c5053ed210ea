#!/usr/bin/env bash
# Quick start 1/2: set up (packages, Release build) and run the main job on the default scene.
set -euo pipefail
cd "$(dirname "$0")"
# Help without installing or building anything.
for a in "$@"; do
  if [[ "$a" == "-h" || "$a" == "--help" ]]; then
    if [[ -x build/cmx ]]; then exec build/cmx demo --help; fi
    cat <<'USAGE'
usage: ./demo.sh [--scene SCENE.json] [--out DIR (out/demo)] [--threads N] [--no-render] [--set KEY=VALUE ...]
Installs the missing Debian packages (as root), builds cmx (Release) into build/, then runs
`cmx demo`: synthesizes the scene (default scenes/drawer_open.json), runs the pipeline, scores it,
renders the figures and writes a report into DIR. --set scene.FIELD=VALUE edits the scene
(scenes/README.md); other keys are pipeline options. After the build, `build/cmx demo --help`
lists every option.
USAGE
    exit 0
  fi
done
# Only the cmx binary: the tests and benchmarks are test.sh's (a first build takes about 12 min on
# 2 quiet cores, the demo about 1 min; see README).
BUILD_TARGET=cmx_app
source scripts/setup.sh
exec "$BUILD_DIR/cmx" demo "$@"
