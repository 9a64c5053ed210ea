#!/usr/bin/env bash
# Quick start 2/2: set up (packages, Release build) and run the whole test suite with ctest.
set -euo pipefail
cd "$(dirname "$0")"
CMAKE_ARGS="-DCMX_BUILD_TESTS=ON -DCMX_BUILD_BENCH=ON ${CMAKE_ARGS:-}"
source scripts/setup.sh
cd "$BUILD_DIR"
ctest --output-on-failure -j"$(nproc)" "$@"
