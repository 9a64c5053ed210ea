#pragma once
// Parameters of a run: one options struct per stage, addressed as "stage.key" (docs/formats.md §7).
//
// Every options struct provides
//   template <class F> void ForEachField(F&& f) { f("key", member, "doc with unit"); ... }
//   void Check() const;   // throws std::invalid_argument("key must be ... (got ...)")
// and keeps its defaults in-class (the paper's values live there and nowhere else).
// OptionSet binds named stages to such structs so that --config FILE.json, --set stage.key=value
// and sweeps all go through one place; unknown stages or keys and wrong types are errors.
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace cmx {

using Json = nlohmann::ordered_json;

namespace detail {
// Field conversion. Supported member types: bool, int, int64, uint64, double, std::string,
// std::vector<int>, std::vector<double>.
void FieldToJson(Json& j, const bool& v);
void FieldToJson(Json& j, const int& v);
void FieldToJson(Json& j, const long& v);
void FieldToJson(Json& j, const unsigned long& v);
void FieldToJson(Json& j, const double& v);
void FieldToJson(Json& j, const std::string& v);
void FieldToJson(Json& j, const std::vector<int>& v);
void FieldToJson(Json& j, const std::vector<double>& v);
// Throw std::invalid_argument("expected <type>") on a type mismatch.
void FieldFromJson(const Json& j, bool& v);
void FieldFromJson(const Json& j, int& v);
void FieldFromJson(const Json& j, long& v);
void FieldFromJson(const Json& j, unsigned long& v);
void FieldFromJson(const Json& j, double& v);
void FieldFromJson(const Json& j, std::string& v);
void FieldFromJson(const Json& j, std::vector<int>& v);
void FieldFromJson(const Json& j, std::vector<double>& v);
/// Parses the text of --set (numbers, true/false, "a,b,c" lists, bare strings) into JSON for
/// a field of the same type as `like`.
Json ParseSetValue(const std::string& text, const Json& like);
}  // namespace detail

/// The fields of an options struct as JSON (key -> value).
template <class T>
Json OptionsToJson(T options) {
  Json j = Json::object();
  options.ForEachField([&](const char* key, auto& member, const char*) { detail::FieldToJson(j[key], member); });
  return j;
}

/// What a stage's keys are to a reader: the parameters the paper defines (marked "[paper]") and
/// the engineering limits and solver internals (marked "[limit]", listed only in full). Every
/// other key is a setting a user tunes.
struct OptionRoles {
  std::vector<std::string> paper;
  std::vector<std::string> limits;
};

class OptionSet {
 public:
  /// Binds a stage name to an options struct (which must outlive the OptionSet). Throws
  /// std::logic_error when `roles` names a key the struct does not have.
  template <class T>
  void Add(const std::string& stage, T* options, const std::string& description = "", const OptionRoles& roles = {}) {
    Stage s;
    s.name = stage;
    s.description = description;
    s.roles = roles;
    s.to_json = [options]() {
      Json j = Json::object();
      options->ForEachField([&](const char* key, auto& member, const char*) { detail::FieldToJson(j[key], member); });
      return j;
    };
    s.set = [options, stage](const std::string& key, const Json& value) {
      bool found = false;
      options->ForEachField([&](const char* k, auto& member, const char*) {
        if (key != k) return;
        found = true;
        try {
          detail::FieldFromJson(value, member);
        } catch (const std::exception& e) {
          throw std::invalid_argument(stage + "." + key + ": " + e.what() + " (got " + value.dump() + ")");
        }
      });
      if (!found) throw std::invalid_argument("unknown option " + stage + "." + key);
    };
    s.docs = [options]() {
      std::vector<std::pair<std::string, std::string>> d;
      options->ForEachField([&](const char* key, auto&, const char* doc) { d.emplace_back(key, doc); });
      return d;
    };
    s.check = [options]() { options->Check(); };
    CheckRoles(s);
    stages_.push_back(std::move(s));
  }

  /// {"stage": {"key": value, ...}, ...} with every effective value.
  Json ToJson() const;
  /// Applies a (possibly partial) config object; `source` names the file in errors.
  void ApplyJson(const Json& config, const std::string& source);
  void ApplyFile(const std::string& path);
  /// "stage.key=value"
  void Set(const std::string& assignment);
  /// Runs every stage's Check(); errors are prefixed with the stage name.
  void Check() const;
  /// Human-readable list of keys by stage: current values, role marks and docs (for --help and
  /// `cmx options`); without limits, the keys marked as limits are left out.
  std::string Describe(bool with_limits = true) const;
  /// Keys in all and keys marked as limits.
  int KeyCount() const;
  int LimitCount() const;
  bool HasStage(const std::string& stage) const;

 private:
  struct Stage {
    std::string name, description;
    std::function<Json()> to_json;
    std::function<void(const std::string&, const Json&)> set;
    std::function<std::vector<std::pair<std::string, std::string>>()> docs;
    std::function<void()> check;
    OptionRoles roles;
  };
  static void CheckRoles(const Stage& s);
  const Stage& Find(const std::string& stage) const;
  std::vector<Stage> stages_;
};

}  // namespace cmx
