#pragma once
// Thread counts and OpenMP's waiting: counts are bounded by the machine, and idle OpenMP threads
// sleep instead of spinning (a spinning team collapses when other processes share the cores).

namespace cmx {

/// This machine's hardware threads (at least 1).
int HardwareThreads();

/// Throws std::invalid_argument("KEY must be in [lo, N] ... (got X)") unless lo <= threads <= N,
/// N = HardwareThreads(); lo = 0 for options where 0 means "all cores".
void CheckThreadCount(const char* key, int threads, int lo);

/// 0 -> HardwareThreads(), else `threads`.
int ResolveThreadCount(int threads);

/// For main(): OpenMP reads its wait policy once, when it is loaded, so unless the user set
/// OMP_WAIT_POLICY the program re-executes itself once with OMP_WAIT_POLICY=PASSIVE. Returns
/// only when no re-execution was needed (or it failed, which is harmless).
void UsePassiveOpenMpWaits(char** argv);
/// The same for the subcommands that compute (not version, help, info, report, nor --help),
/// which are spared the second start of the program.
void UsePassiveOpenMpWaitsFor(int argc, char** argv);

}  // namespace cmx
