#!/usr/bin/env bash
# Quick start 2/2: set up (packages, Release build) and run the whole test suite with ctest.
set -euo pipefail
cd "$(dirname "$0")"
source scripts/setup.sh
cd "$BUILD_DIR"
ctest --output-on-failure -j"$(nproc)" "$@"
