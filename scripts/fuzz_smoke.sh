#!/usr/bin/env bash
# A bounded libFuzzer run of every reader's fuzz target (tests/fuzz/), seeded from
# tests/fuzz/corpus/<target>/ (read only: new inputs go to a scratch copy).
#   scripts/fuzz_smoke.sh BUILD_DIR [SECONDS_PER_TARGET (60)]
# BUILD_DIR is a -DCMX_FUZZ=ON build (scripts/sanitize_core.sh makes one). Prints the executions
# per target; a crash, leak, sanitizer report or timeout fails with the reproducer's path.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: fuzz_smoke.sh BUILD_DIR [SECONDS]" >&2; exit 2; }
build=$1
seconds=${2:-60}
[[ "$seconds" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz_smoke: SECONDS must be a positive integer, got '$seconds'" >&2; exit 2; }
root="$(cd "$(dirname "$0")/.." && pwd)"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failed=0
printf '%-18s %12s %10s\n' target executions "exec/s"
for bin in "$build"/tests/fuzz/fuzz_*; do
  [ -x "$bin" ] || continue
  t=$(basename "$bin")
  mkdir -p "$work/$t" "$work/$t-artifacts"
  seeds="$root/tests/fuzz/corpus/$t"
  log="$work/$t.log"
  # -timeout: one input taking longer than 30 s is a hang (a slow OpenEXR header under the
  # sanitizers takes 3 s on a quiet machine); -rss_limit_mb: a memory bomb.
  if ! (cd "$work" && "$bin" -max_total_time="$seconds" -print_final_stats=1 -timeout=30 -rss_limit_mb=3072 \
          -artifact_prefix="$work/$t-artifacts/" "$work/$t" ${seeds:+$( [ -d "$seeds" ] && echo "$seeds")} >"$log" 2>&1); then
    failed=1
    mkdir -p "$root/fuzz-findings"
    cp "$work/$t-artifacts/"* "$root/fuzz-findings/" 2>/dev/null || true
    echo "fuzz_smoke: $t FAILED; its log:" >&2
    tail -40 "$log" >&2
    echo "reproducers copied to fuzz-findings/ (run: $bin fuzz-findings/FILE)" >&2
  fi
  execs=$(awk '/stat::number_of_executed_units/ { print $2 }' "$log")
  rate=$(awk '/stat::average_exec_per_sec/ { print $2 }' "$log")
  printf '%-18s %12s %10s\n' "$t" "${execs:-?}" "${rate:-?}"
done
exit "$failed"
