#pragma once
// Counter-based random numbers: a value is a pure function of (seed, frame, pixel, stream), so
// the output does not depend on the thread count or the order pixels are processed in.
#include <cmath>
#include <cstdint>

namespace cmx::synth {

inline uint64_t Mix64(uint64_t x) {  // splitmix64 finalizer
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}
inline uint64_t HashKey(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0) {
  return Mix64(Mix64(Mix64(seed ^ 0x5eedf00dull) ^ a) ^ (b * 0x100000001b3ull + c));
}
/// Uniform in [0, 1).
inline double Uniform01(uint64_t key) { return static_cast<double>(key >> 11) * (1.0 / 9007199254740992.0); }
/// Standard normal (Box-Muller on two derived uniforms).
inline double Gaussian(uint64_t key) {
  const double u1 = 1.0 - Uniform01(Mix64(key ^ 0x1234567ull));  // (0, 1]
  const double u2 = Uniform01(Mix64(key ^ 0x89abcdefull));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}
inline uint64_t HashString(const char* s) {
  uint64_t h = 1469598103934665603ull;
  for (; *s; ++s) h = (h ^ static_cast<unsigned char>(*s)) * 1099511628211ull;
  return h;
}

}  // namespace cmx::synth
