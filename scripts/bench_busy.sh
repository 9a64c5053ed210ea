#!/bin/bash
# cmx run under a competing busy process: --threads 1 against --threads 2 (or any two counts) in
# alternating runs on the same sequence, while BUSY processes spin on the cores (as other jobs do
# on a shared CI runner). Prints each round's wall seconds and ratio B / A, then the median ratio.
#   scripts/bench_busy.sh CMX SEQ [ROUNDS (3)] [THREADS_A (1)] [THREADS_B (2)]
# Environment: BUSY (number of spinning processes, default: the number of cores); OMP_WAIT_POLICY
# is passed on (unset: cmx's own default).
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: bench_busy.sh CMX SEQ [ROUNDS] [THREADS_A] [THREADS_B]" >&2; exit 2; }
cmx=$1
seq=$2
rounds=${3:-3}
ta=${4:-1}
tb=${5:-2}
busy=${BUSY:-$(nproc)}
[ -x "$cmx" ] || { echo "bench_busy: $cmx is not an executable" >&2; exit 2; }
[ -d "$seq" ] || { echo "bench_busy: $seq is not a folder" >&2; exit 2; }
for n in "$rounds" "$ta" "$tb" "$busy"; do
  [[ "$n" =~ ^[0-9]+$ ]] || { echo "bench_busy: '$n' is not a non-negative integer" >&2; exit 2; }
done
work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
for _ in $(seq "$busy"); do
  (while :; do :; done) &
  pids+=($!)
done
# Wall seconds of one run (a failed run is an error: the ratio would mean nothing).
run() {
  local t0 t1
  t0=$(date +%s.%N)
  "$cmx" -q run "$seq" --out "$work/run" --threads "$1" >"$work/log" 2>&1 || { cat "$work/log" >&2; exit 1; }
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }'
}
echo "cmx run $seq under $busy busy processes on $(nproc) cores: --threads $ta (A) against --threads $tb (B)"
printf '%-6s %10s %10s %8s\n' round "A [s]" "B [s]" "B/A"
ratios=()
for r in $(seq "$rounds"); do
  a=$(run "$ta")
  b=$(run "$tb")
  q=$(awk -v a="$a" -v b="$b" 'BEGIN { print b / a }')
  ratios+=("$q")
  printf '%-6s %10.2f %10.2f %8.3f\n' "$r" "$a" "$b" "$q"
done
printf '%s\n' "${ratios[@]}" | sort -g | awk '{ v[NR] = $1 } END { m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2; printf "median B/A %.3f over %d rounds\n", m, NR }'
