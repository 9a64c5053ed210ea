#include "core/options.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/fs.h"

namespace cmx {
namespace detail {

void FieldToJson(Json& j, const bool& v) { j = v; }
void FieldToJson(Json& j, const int& v) { j = v; }
void FieldToJson(Json& j, const long& v) { j = v; }
void FieldToJson(Json& j, const unsigned long& v) { j = v; }
void FieldToJson(Json& j, const double& v) { j = v; }
void FieldToJson(Json& j, const std::string& v) { j = v; }
void FieldToJson(Json& j, const std::vector<int>& v) { j = v; }
void FieldToJson(Json& j, const std::vector<double>& v) { j = v; }

void FieldFromJson(const Json& j, bool& v) {
  if (!j.is_boolean()) throw std::invalid_argument("expected true or false");
  v = j.get<bool>();
}
template <class T>
static T IntegerFrom(const Json& j) {
  if (j.is_number_integer()) {
    if (j.is_number_unsigned()) {
      const auto u = j.get<unsigned long long>();
      if (u > static_cast<unsigned long long>(std::numeric_limits<T>::max())) throw std::invalid_argument("integer out of range");
      return static_cast<T>(u);
    }
    const auto s = j.get<long long>();
    if (s < static_cast<long long>(std::numeric_limits<T>::min()) ||
        (s > 0 && static_cast<unsigned long long>(s) > static_cast<unsigned long long>(std::numeric_limits<T>::max())))
      throw std::invalid_argument("integer out of range");
    return static_cast<T>(s);
  }
  // 3.0 is accepted as 3: JSON writers often emit integral doubles.
  if (j.is_number_float()) {
    const double d = j.get<double>();
    if (std::floor(d) == d && std::abs(d) < 9e15) return IntegerFrom<T>(Json(static_cast<long long>(d)));
  }
  throw std::invalid_argument("expected an integer");
}
void FieldFromJson(const Json& j, int& v) { v = IntegerFrom<int>(j); }
void FieldFromJson(const Json& j, long& v) { v = IntegerFrom<long>(j); }
void FieldFromJson(const Json& j, unsigned long& v) { v = IntegerFrom<unsigned long>(j); }
// No option takes inf or nan: they would be written to result.json as null.
void FieldFromJson(const Json& j, double& v) {
  if (!j.is_number() || !std::isfinite(j.get<double>())) throw std::invalid_argument("expected a finite number");
  v = j.get<double>();
}
void FieldFromJson(const Json& j, std::string& v) {
  if (!j.is_string()) throw std::invalid_argument("expected a string");
  v = j.get<std::string>();
}
void FieldFromJson(const Json& j, std::vector<int>& v) {
  if (!j.is_array()) throw std::invalid_argument("expected a list of integers");
  std::vector<int> out;
  for (const auto& e : j) out.push_back(IntegerFrom<int>(e));
  v = out;
}
void FieldFromJson(const Json& j, std::vector<double>& v) {
  if (!j.is_array()) throw std::invalid_argument("expected a list of numbers");
  std::vector<double> out;
  for (const auto& e : j) {
    if (!e.is_number() || !std::isfinite(e.get<double>())) throw std::invalid_argument("expected a list of finite numbers");
    out.push_back(e.get<double>());
  }
  v = out;
}

static Json ParseScalar(const std::string& text) {
  if (text == "true") return true;
  if (text == "false") return false;
  // Numbers as JSON numbers (integers stay integers); anything else is a string.
  try {
    size_t used = 0;
    const long long i = std::stoll(text, &used);
    if (used == text.size()) return i;
  } catch (...) {
  }
  try {
    size_t used = 0;
    const double d = std::stod(text, &used);
    if (used == text.size()) return d;
  } catch (...) {
  }
  return text;
}

Json ParseSetValue(const std::string& text, const Json& like) {
  if (like.is_array()) {
    Json list = Json::array();
    if (text.empty()) return list;
    std::stringstream s(text);
    std::string item;
    while (std::getline(s, item, ',')) list.push_back(ParseScalar(item));
    return list;
  }
  if (like.is_string()) return text;
  return ParseScalar(text);
}

}  // namespace detail

const OptionSet::Stage& OptionSet::Find(const std::string& stage) const {
  for (const Stage& s : stages_)
    if (s.name == stage) return s;
  std::string known;
  for (const Stage& s : stages_) known += (known.empty() ? "" : ", ") + s.name;
  throw std::invalid_argument("unknown option stage \"" + stage + "\" (known: " + known + ")");
}

bool OptionSet::HasStage(const std::string& stage) const {
  for (const Stage& s : stages_)
    if (s.name == stage) return true;
  return false;
}

Json OptionSet::ToJson() const {
  Json j = Json::object();
  for (const Stage& s : stages_) j[s.name] = s.to_json();
  return j;
}

void OptionSet::ApplyJson(const Json& config, const std::string& source) {
  if (!config.is_object()) throw std::invalid_argument(source + ": options must be a JSON object {\"stage\": {...}}");
  for (const auto& [stage, values] : config.items()) {
    try {
      const Stage& s = Find(stage);
      if (!values.is_object()) throw std::invalid_argument("\"" + stage + "\" must be an object of key: value");
      for (const auto& [key, value] : values.items()) s.set(key, value);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(source + ": " + e.what());
    }
  }
}

void OptionSet::ApplyFile(const std::string& path) { ApplyJson(ReadJsonFile(path), path); }

void OptionSet::Set(const std::string& assignment) {
  const auto eq = assignment.find('=');
  const auto dot = assignment.find('.');
  if (eq == std::string::npos || dot == std::string::npos || dot > eq)
    throw std::invalid_argument("--set expects stage.key=value (got \"" + assignment + "\")");
  const std::string stage = assignment.substr(0, dot);
  const std::string key = assignment.substr(dot + 1, eq - dot - 1);
  const std::string text = assignment.substr(eq + 1);
  const Stage& s = Find(stage);
  const Json current = s.to_json();
  if (!current.contains(key)) throw std::invalid_argument("unknown option " + stage + "." + key);
  s.set(key, detail::ParseSetValue(text, current.at(key)));
}

void OptionSet::Check() const {
  for (const Stage& s : stages_) {
    try {
      s.check();
    } catch (const std::invalid_argument& e) {
      // Some stages' checks already name their keys in full ("nonrigid.x", for direct callers).
      const std::string what = e.what(), prefix = s.name + ".";
      throw std::invalid_argument(what.compare(0, prefix.size(), prefix) == 0 ? what : prefix + what);
    }
  }
}

namespace {
bool Contains(const std::vector<std::string>& v, const std::string& k) { return std::find(v.begin(), v.end(), k) != v.end(); }
}  // namespace

void OptionSet::CheckRoles(const Stage& s) {
  const auto docs = s.docs();
  for (const auto* list : {&s.roles.paper, &s.roles.limits})
    for (const std::string& k : *list) {
      const bool known = std::any_of(docs.begin(), docs.end(), [&](const auto& d) { return d.first == k; });
      if (!known) throw std::logic_error("option roles of stage " + s.name + " name no key " + k);
      if (Contains(s.roles.paper, k) && Contains(s.roles.limits, k))
        throw std::logic_error("option " + s.name + "." + k + " is both a paper parameter and a limit");
    }
}

std::string OptionSet::Describe(bool with_limits) const {
  std::ostringstream out;
  for (const Stage& s : stages_) {
    out << s.name << (s.description.empty() ? "" : "  (" + s.description + ")") << "\n";
    const Json values = s.to_json();
    for (const auto& [key, doc] : s.docs()) {
      const bool limit = Contains(s.roles.limits, key);
      if (limit && !with_limits) continue;
      const char* mark = Contains(s.roles.paper, key) ? "[paper] " : limit ? "[limit] " : "";
      out << "  " << s.name << "." << key << " = " << values.at(key).dump() << "  " << mark << doc << "\n";
    }
  }
  return out.str();
}

int OptionSet::KeyCount() const {
  int n = 0;
  for (const Stage& s : stages_) n += static_cast<int>(s.docs().size());
  return n;
}

int OptionSet::LimitCount() const {
  int n = 0;
  for (const Stage& s : stages_) n += static_cast<int>(s.roles.limits.size());
  return n;
}

}  // namespace cmx
