#pragma once
// Small validation helpers for options' Check(): messages name the key and the allowed range.
#include <sstream>
#include <stdexcept>
#include <string>

namespace cmx {

template <class T>
void CheckRange(const char* key, T value, T lo, T hi) {
  if (!(value >= lo && value <= hi)) {
    std::ostringstream s;
    s << key << " must be in [" << lo << ", " << hi << "] (got " << value << ")";
    throw std::invalid_argument(s.str());
  }
}
template <class T>
void CheckPositive(const char* key, T value) {
  if (!(value > T(0))) {
    std::ostringstream s;
    s << key << " must be > 0 (got " << value << ")";
    throw std::invalid_argument(s.str());
  }
}
template <class T>
void CheckPositiveUpTo(const char* key, T value, T hi) {
  if (!(value > T(0) && value <= hi)) {
    std::ostringstream s;
    s << key << " must be in (0, " << hi << "] (got " << value << ")";
    throw std::invalid_argument(s.str());
  }
}
template <class T>
void CheckNonNegative(const char* key, T value) {
  if (!(value >= T(0))) {
    std::ostringstream s;
    s << key << " must be >= 0 (got " << value << ")";
    throw std::invalid_argument(s.str());
  }
}
inline void CheckOneOf(const char* key, const std::string& value, std::initializer_list<const char*> allowed) {
  std::string list;
  for (const char* a : allowed) {
    if (value == a) return;
    list += (list.empty() ? "" : " | ") + std::string(a);
  }
  throw std::invalid_argument(std::string(key) + " must be one of " + list + " (got \"" + value + "\")");
}

}  // namespace cmx
