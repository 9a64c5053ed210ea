#!/usr/bin/env bash
# Quick start 1/2: set up (packages, Release build) and run the main job on the default scene.
set -euo pipefail
cd "$(dirname "$0")"
source scripts/setup.sh
exec "$BUILD_DIR/cmx" demo "$@"
