#pragma once
// Deterministic parallel reductions of the registration: partial sums per fixed chunk of
// kChunk items, summed in chunk order, give the same result on any thread count.
#include <vector>

namespace cmx {

constexpr int kChunk = 256;

inline int Chunks(int n) { return (n + kChunk - 1) / kChunk; }

/// Sum of the first `chunks` partials, in chunk order. Inside a parallel region every thread
/// computes it itself after the loop's barrier, and all get the same value.
inline double SumOf(const std::vector<double>& partial, int chunks) {
  double sum = 0;
  for (int ch = 0; ch < chunks; ++ch) sum += partial[ch];
  return sum;
}

}  // namespace cmx
