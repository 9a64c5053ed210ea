#pragma once
// Range-checked reads of single JSON values: a wrong type or an out-of-range integer is an
// error naming the file and the field, never a silent truncation (get<int>() of 4294967456 is
// 160) or a bare nlohmann "type_error.302".
#include <cstdint>
#include <string>

#include "core/options.h"

namespace cmx {

/// Upper bound of frame counts and frame indices read from JSON files (10 million frames, 92
/// hours at 30 fps): far beyond any recording, and sums of two stay far from int overflow.
inline constexpr int64_t kMaxFrameCount = 10'000'000;

/// `v` as an integer in [lo, hi]; throws std::runtime_error
/// "FILE: field 'FIELD' must be an integer in [lo, hi] (got ...)".
int64_t JsonInteger(const Json& v, int64_t lo, int64_t hi, const std::string& file, const std::string& field);
/// `v` as a finite number; throws "FILE: field 'FIELD' must be a number (got ...)".
double JsonNumber(const Json& v, const std::string& file, const std::string& field);
/// `v` as a string; throws "FILE: field 'FIELD' must be a string (got ...)".
std::string JsonString(const Json& v, const std::string& file, const std::string& field);

/// The member `key` of object `j` read as above, or `fallback` when `j` has no such member.
int64_t JsonIntegerOr(const Json& j, const char* key, int64_t fallback, int64_t lo, int64_t hi, const std::string& file,
                      const std::string& where = "");
std::string JsonStringOr(const Json& j, const char* key, const std::string& fallback, const std::string& file,
                         const std::string& where = "");

}  // namespace cmx
