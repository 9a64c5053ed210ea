#!/usr/bin/env bash
# The sanitizer job (run by .ci/run after ./test.sh): clang with AddressSanitizer +
# UndefinedBehaviorSanitizer, the core test suite (the libraries every stage reads through:
# images, sequences, options, file formats, output folders), then a bounded libFuzzer run of every
# reader (scripts/fuzz_smoke.sh, FUZZ_SECONDS per target, default 60).
# Environment: BUILD_DIR (default build-fuzz/), FUZZ_SECONDS.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${BUILD_DIR:-$ROOT/build-fuzz}"
FUZZ_SECONDS="${FUZZ_SECONDS:-60}"

# The packages of the normal build (scripts/setup.sh installs them) plus clang, its sanitizer
# and fuzzer runtimes and its OpenMP.
missing=()
for p in clang-14 libclang-rt-14-dev libomp-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  if [[ $(id -u) -ne 0 ]]; then
    echo "the sanitizer job needs: apt-get install -y ${missing[*]} (as root)" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}" >/dev/null
fi

CORE_TESTS=(core_camera_test core_sequence_test core_backproject_test core_real_data_test core_options_test core_io_test
            core_output_dir_test core_run_folder_test core_frame_store_test)
cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMX_FUZZ=ON -DCMX_BUILD_TESTS=ON -DCMX_BUILD_BENCH=OFF >/dev/null
cmake --build "$BUILD" -j"$(nproc)" --target "${CORE_TESTS[@]}" output_fault_helper fuzz_all

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$ROOT/tests/sanitizers/lsan.supp:fast_unwind_on_malloc=0"
status=0
for t in "${CORE_TESTS[@]}"; do
  echo "== $t (ASan + UBSan)"
  (cd "$BUILD/tests" && "./$t" --gtest_brief=1) || status=1
done
echo "== fuzz smoke, ${FUZZ_SECONDS} s per target"
"$ROOT/scripts/fuzz_smoke.sh" "$BUILD" "$FUZZ_SECONDS" || status=1
exit "$status"
