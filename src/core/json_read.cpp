#include "core/json_read.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace cmx {
namespace {

// The offending value as JSON text, shortened so a huge array does not flood the message.
std::string Shown(const Json& v) {
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

[[noreturn]] void Fail(const std::string& file, const std::string& field, const std::string& what, const Json& v) {
  throw std::runtime_error(file + ": field '" + field + "' " + what + " (got " + Shown(v) + ")");
}

std::string FieldName(const std::string& where, const char* key) { return where.empty() ? key : where + "." + key; }

}  // namespace

int64_t JsonInteger(const Json& v, int64_t lo, int64_t hi, const std::string& file, const std::string& field) {
  const std::string range = "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (!v.is_number_integer()) Fail(file, field, range, v);
  // Unsigned values above INT64_MAX would wrap in get<int64_t>(): compare them unsigned.
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (hi < 0 || u > static_cast<uint64_t>(hi) || (lo > 0 && u < static_cast<uint64_t>(lo))) Fail(file, field, range, v);
    return static_cast<int64_t>(u);
  }
  const int64_t x = v.get<int64_t>();
  if (x < lo || x > hi) Fail(file, field, range, v);
  return x;
}

double JsonNumber(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_number()) Fail(file, field, "must be a number", v);
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(file, field, "must be a finite number", v);
  return d;
}

std::string JsonString(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_string()) Fail(file, field, "must be a string", v);
  return v.get<std::string>();
}

int64_t JsonIntegerOr(const Json& j, const char* key, int64_t fallback, int64_t lo, int64_t hi, const std::string& file,
                      const std::string& where) {
  if (!j.is_object() || !j.contains(key)) return fallback;
  return JsonInteger(j.at(key), lo, hi, file, FieldName(where, key));
}

std::string JsonStringOr(const Json& j, const char* key, const std::string& fallback, const std::string& file,
                         const std::string& where) {
  if (!j.is_object() || !j.contains(key)) return fallback;
  return JsonString(j.at(key), file, FieldName(where, key));
}

}  // namespace cmx
