#pragma once
// Thread counts, bounded by the machine. (Idle OpenMP threads sleep instead of spinning: the
// wait policy is set before OpenMP loads, in src/app/main.cpp.)

namespace cmx {

/// This machine's hardware threads (at least 1).
int HardwareThreads();

/// Throws std::invalid_argument("KEY must be in [lo, N] ... (got X)") unless lo <= threads <= N,
/// N = HardwareThreads(); lo = 0 for options where 0 means "all cores".
void CheckThreadCount(const char* key, int threads, int lo);

/// 0 -> HardwareThreads(), else `threads`.
int ResolveThreadCount(int threads);

}  // namespace cmx
