#!/bin/bash
# scripts/bench_ab.sh on two fake benchmark binaries with scripted times: the per-round ratios,
# their median (not mean) per row, and its errors (a binary that fails, a filter that matches
# nothing, a bad round count).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
ab="$root/scripts/bench_ab.sh"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "bench_ab_test: $*" >&2; exit 1; }

# Fake binaries: each call prints the next round's times (from a counter file), as Google
# Benchmark's console does with repetitions (aggregate lines only).
make_fake() {  # name, times of BM_X per round, times of BM_Y per round
  cat > "$dir/$1" <<FAKE
#!/bin/bash
n=\$(cat "$dir/$1.count" 2>/dev/null || echo 0); echo \$((n + 1)) > "$dir/$1.count"
x=($2); y=($3)
case "\$*" in *--benchmark_filter=none*) exit 0 ;; esac
echo "BM_X/real_time_mean \${x[\$n]} ms \${x[\$n]} ms 3"
echo "BM_X/real_time_median \${x[\$n]} ms \${x[\$n]} ms 3 points=1k"
echo "BM_Y/real_time_median \${y[\$n]} ms \${y[\$n]} ms 3"
echo "BM_Y/real_time_stddev 0.1 ms 0.1 ms 3"
FAKE
  chmod +x "$dir/$1"
}
make_fake a "10 10 10" "4 4 4"
make_fake b "5 6 20" "4 2 4"
out=$("$ab" "$dir/a" "$dir/b" 3 any)
echo "$out"
grep -q "^3 .* 2.000  BM_X/real_time$" <<<"$out" || fail "round 3's ratio of BM_X is not 2.000"
grep -q "^median B/A over 3 rounds: 0.600  BM_X/real_time$" <<<"$out" || fail "BM_X's median ratio is not 0.600 (the mean would be 1.033)"
grep -q "^median B/A over 3 rounds: 1.000  BM_Y/real_time$" <<<"$out" || fail "BM_Y's median ratio is not 1.000"
[ "$(grep -c '^[123] ' <<<"$out")" = 6 ] || fail "not 2 rows x 3 rounds"

# Errors: exit non-zero with a message naming the problem.
rm -f "$dir"/*.count
if "$ab" "$dir/a" "$dir/b" 3 none 2>"$dir/err"; then fail "a filter matching nothing passed"; fi
grep -q "no benchmark matched" "$dir/err" || fail "no message for a filter matching nothing"
printf '#!/bin/sh\nexit 3\n' > "$dir/broken" && chmod +x "$dir/broken"
if "$ab" "$dir/a" "$dir/broken" 1 any 2>"$dir/err"; then fail "a failing binary passed"; fi
grep -q "broken failed" "$dir/err" || fail "no message naming the failing binary"
if "$ab" "$dir/a" "$dir/b" 0 any 2>"$dir/err"; then fail "0 rounds passed"; fi
grep -q "ROUNDS must be a positive integer" "$dir/err" || fail "no message for 0 rounds"
if "$ab" "$dir/a" "$dir/missing" 2>"$dir/err"; then fail "a missing binary passed"; fi
grep -q "missing is not an executable" "$dir/err" || fail "no message for a missing binary"
echo "bench_ab_test: ok"
