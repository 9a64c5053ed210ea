#pragma once
// Strict reading of one JSON object of a scene file: every read marks its key, Finish() rejects
// the keys nobody read (typos), and every error names the file and the full field path.
#include <Eigen/Core>
#include <cstdio>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/options.h"

namespace cmx::synth {

class Fields {
 public:
  Fields(const Json& j, std::string path, std::string file) : j_(j), path_(std::move(path)), file_(std::move(file)) {
    if (!j_.is_object()) throw Error("", "must be an object (got " + Short(j_) + ")");
  }

  std::invalid_argument Error(const std::string& key, const std::string& what) const {
    const std::string name = key.empty() ? (path_.empty() ? std::string("<top level>") : path_) : Path(key);
    return std::invalid_argument(file_ + ": field '" + name + "' " + what);
  }
  std::string Path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& file() const { return file_; }
  bool Has(const std::string& key) const { return j_.contains(key); }

  const Json* Raw(const std::string& key) {
    used_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  double Num(const std::string& key, double def) {
    const Json* v = Raw(key);
    if (!v) return def;
    if (!v->is_number()) throw Error(key, "must be a number (got " + Short(*v) + ")");
    return v->get<double>();
  }
  double NumIn(const std::string& key, double def, double lo, double hi) {
    const double x = Num(key, def);
    if (!(x >= lo && x <= hi)) throw Error(key, "must be in [" + Fmt(lo) + ", " + Fmt(hi) + "] (got " + Fmt(x) + ")");
    return x;
  }
  double Positive(const std::string& key, double def, double hi = 1e9) {
    const double x = Num(key, def);
    if (!(x > 0 && x <= hi)) throw Error(key, "must be > 0 and <= " + Fmt(hi) + " (got " + Fmt(x) + ")");
    return x;
  }
  long Int(const std::string& key, long def, long lo, long hi) {
    const Json* v = Raw(key);
    if (!v) return def;
    if (!v->is_number_integer()) throw Error(key, "must be an integer (got " + Short(*v) + ")");
    const long x = v->get<long>();
    if (x < lo || x > hi) throw Error(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " + std::to_string(x) + ")");
    return x;
  }
  bool Bool(const std::string& key, bool def) {
    const Json* v = Raw(key);
    if (!v) return def;
    if (!v->is_boolean()) throw Error(key, "must be true or false (got " + Short(*v) + ")");
    return v->get<bool>();
  }
  std::string Str(const std::string& key, const std::string& def) {
    const Json* v = Raw(key);
    if (!v) return def;
    if (!v->is_string()) throw Error(key, "must be a string (got " + Short(*v) + ")");
    return v->get<std::string>();
  }
  std::string OneOf(const std::string& key, const std::string& def, const std::vector<std::string>& allowed) {
    const std::string s = Str(key, def);
    std::string list;
    for (const auto& a : allowed) {
      if (s == a) return s;
      list += (list.empty() ? "" : " | ") + a;
    }
    throw Error(key, "must be one of " + list + " (got \"" + s + "\")");
  }
  Eigen::VectorXd Vec(const std::string& key, const Eigen::VectorXd& def) {
    const Json* v = Raw(key);
    if (!v) return def;
    if (!v->is_array() || v->size() != static_cast<size_t>(def.size()))
      throw Error(key, "must be an array of " + std::to_string(def.size()) + " numbers (got " + Short(*v) + ")");
    Eigen::VectorXd out(def.size());
    for (int i = 0; i < def.size(); ++i) {
      if (!(*v)[i].is_number()) throw Error(key, "must be an array of numbers (got " + Short(*v) + ")");
      out[i] = (*v)[i].get<double>();
    }
    return out;
  }
  Eigen::Vector3d Vec3(const std::string& key, const Eigen::Vector3d& def) { return Vec(key, def); }
  Eigen::Vector2d Vec2(const std::string& key, const Eigen::Vector2d& def) { return Vec(key, def); }
  Eigen::Vector3d PositiveVec3(const std::string& key, const Eigen::Vector3d& def) {
    const Eigen::Vector3d v = Vec3(key, def);
    if (!(v.minCoeff() > 0)) throw Error(key, "must have all sizes > 0 (got " + Short(Raw(key) ? *Raw(key) : Json()) + ")");
    return v;
  }
  /// Nested object; absent = empty object (all defaults).
  Fields Sub(const std::string& key) {
    const Json* v = Raw(key);
    static const Json kEmpty = Json::object();
    return Fields(v ? *v : kEmpty, Path(key), file_);
  }
  void Finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!used_.count(it.key())) {
        std::string known;
        for (const auto& k : used_) known += (known.empty() ? "" : ", ") + k;
        throw Error(it.key(), "is unknown here (known fields: " + known + ")");
      }
  }

  static std::string Short(const Json& j) {
    std::string s = j.dump();
    return s.size() > 60 ? s.substr(0, 57) + "..." : s;
  }
  static std::string Fmt(double x) {
    char b[64];
    std::snprintf(b, sizeof b, "%g", x);
    return b;
  }

 private:
  const Json& j_;
  std::string path_, file_;
  std::set<std::string> used_;
};

}  // namespace cmx::synth
