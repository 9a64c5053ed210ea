#!/bin/bash
# A/B timing of two builds of a Google Benchmark binary, in alternating runs. The shared 2-core
# machines drift by tens of percent within minutes, so only runs side by side compare: per
# round, A then B, each binary's median of REPS repetitions per benchmark row; then per row the
# ratio B / A of each round and the median ratio over the rounds.
#   scripts/bench_ab.sh BENCH_A BENCH_B [ROUNDS (3)] [FILTER (one non-rigid frame as cmx run tracks, 20k points)]
# e.g. scripts/bench_ab.sh /tmp/bench_nonrigid_before build/bench/bench_nonrigid 3
# Environment: REPS (3); OMP_WAIT_POLICY is passed on (unset: the OpenMP default, as cmx runs).
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: bench_ab.sh BENCH_A BENCH_B [ROUNDS] [FILTER]" >&2; exit 2; }
a=$1
b=$2
rounds=${3:-3}
filter=${4:-'BM_NonRigidFrame/stride:4/threads:2/frame_stride:2/icp:5/cg:10/warm:0/node_mm:0/'}
reps=${REPS:-3}
for x in "$a" "$b"; do [ -x "$x" ] || { echo "bench_ab: $x is not an executable" >&2; exit 2; }; done
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "bench_ab: ROUNDS must be a positive integer, got '$rounds'" >&2; exit 2; }
[[ "$reps" =~ ^[1-9][0-9]*$ ]] || { echo "bench_ab: REPS must be a positive integer, got '$reps'" >&2; exit 2; }
times=$(mktemp)
trap 'rm -f "$times"' EXIT
for r in $(seq "$rounds"); do
  for side in A B; do
    bin=$a
    [ "$side" = B ] && bin=$b
    # Console lines "NAME[_median]  TIME UNIT  CPU UNIT  ITERATIONS counters..." (the aggregate
    # lines with repetitions, the one run's line without).
    if ! "$bin" --benchmark_filter="$filter" --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true 2>/dev/null |
      awk -v r="$r" -v s="$side" -v reps="$reps" '
        reps > 1 && $1 ~ /_median$/ { name = $1; sub(/_median$/, "", name); print r, s, name, $2, $3 }
        reps == 1 && $1 ~ /^[A-Za-z_]/ && $3 ~ /^(ns|us|ms|s)$/ { print r, s, $1, $2, $3 }' >> "$times"; then
      echo "bench_ab: $bin failed" >&2
      exit 1
    fi
  done
done
[ -s "$times" ] || { echo "bench_ab: no benchmark matched '$filter'" >&2; exit 1; }
# Per row and round: A, B and B / A (one binary's rows share a unit), the ratios also into
# $ratios; then the median ratio per row.
ratios=$(mktemp)
trap 'rm -f "$times" "$ratios"' EXIT
awk -v ratios="$ratios" '
  { key = $3 SUBSEP $1; t[key, $2] = $4; unit[$3] = $5
    if (!($3 in seen)) { seen[$3] = 1; order[++rows] = $3 }
    if ($1 > last) last = $1 }
  END {
    printf "%-6s %12s %12s %8s  %s\n", "round", "A", "B", "B/A", "benchmark"
    for (k = 1; k <= rows; ++k) {
      row = order[k]
      for (r = 1; r <= last; ++r) {
        key = row SUBSEP r
        if (!((key, "A") in t) || !((key, "B") in t)) { printf "bench_ab: %s missing in round %d\n", row, r > "/dev/stderr"; exit 1 }
        ratio = t[key, "B"] / t[key, "A"]
        printf "%-6d %9.3f %-2s %9.3f %-2s %8.3f  %s\n", r, t[key, "A"], unit[row], t[key, "B"], unit[row], ratio, row
        printf "%d %.6f %s\n", k, ratio, row > ratios
      }
    }
  }' "$times"
sort -k1,1n -k2,2g "$ratios" | awk '
  { v[$1, ++n[$1]] = $2; name[$1] = $3; if ($1 > rows) rows = $1 }
  END {
    for (k = 1; k <= rows; ++k) {
      m = n[k]
      med = (m % 2) ? v[k, (m + 1) / 2] : (v[k, m / 2] + v[k, m / 2 + 1]) / 2
      printf "median B/A over %d rounds: %.3f  %s\n", m, med, name[k]
    }
  }'
