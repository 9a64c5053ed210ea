#pragma once
// Null-safe lookup of a nested JSON value: At(j, {"a", "b"}) is j["a"]["b"], or null when any
// step is missing (metrics files may lack optional keys).
#include <initializer_list>

#include "core/options.h"

namespace cmx {

inline const Json& At(const Json& j, std::initializer_list<const char*> path) {
  static const Json null_json;
  const Json* p = &j;
  for (const char* k : path) {
    if (!p->is_object() || !p->contains(k)) return null_json;
    p = &(*p)[k];
  }
  return *p;
}

}  // namespace cmx
