#!/usr/bin/env bash
# Installs the missing Debian 12 packages (as root) and configures + builds cmx in Release.
# Sourced by demo.sh and test.sh. BUILD_DIR (default build/), CMAKE_ARGS and BUILD_TARGET may be set.
set -euo pipefail

PACKAGES=(build-essential cmake pkg-config git python3 util-linux
  libeigen3-dev libpcl-dev libceres-dev libopencv-dev libembree-dev libosmesa6-dev
  libpng-dev libopenexr-dev libgtest-dev libgmock-dev libbenchmark-dev nlohmann-json3-dev
  libcli11-dev libnanoflann-dev libspectra-dev libtbb-dev)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  if [[ $(id -u) -ne 0 ]]; then
    echo "cmx needs these Debian packages; run as root:" >&2
    echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
    exit 1
  fi
  echo "installing ${#missing[@]} Debian packages (PCL's install takes about 5 minutes)..." >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}" >/dev/null
fi

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${BUILD_DIR:-$ROOT/build}"
cmake -S "$ROOT" -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-} >/dev/null
# BUILD_TARGET: what to build (default everything configured; demo.sh: the cmx binary alone).
cmake --build "$BUILD_DIR" -j"$(nproc)" ${BUILD_TARGET:+--target "$BUILD_TARGET"}
