// Options: --config FILE.json (any JSON, duplicate keys) and --set stage.key=value lines, on
// stages with every supported field type and real checks (back-projection, sequence input).
#include <exception>
#include <sstream>

#include "core/backproject.h"
#include "core/options.h"
#include "core/sequence.h"
#include "fuzz_input.h"

namespace {

// One field of each type OptionSet supports.
struct AllTypes {
  bool b = false;
  int i = 1;
  long l = 2;
  unsigned long u = 3;
  double d = 0.5;
  std::string s = "x";
  std::vector<int> vi{1, 2};
  std::vector<double> vd{0.5};
  template <class F>
  void ForEachField(F&& f) {
    f("b", b, "");
    f("i", i, "");
    f("l", l, "");
    f("u", u, "");
    f("d", d, "");
    f("s", s, "");
    f("vi", vi, "");
    f("vd", vd, "");
  }
  void Check() const {}
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cmx::BackProjectOptions model;
  cmx::SequenceInputOptions input;
  AllTypes all;
  cmx::OptionSet set;
  set.Add("model", &model);
  set.Add("input", &input);
  set.Add("all", &all);
  try {
    if (size > 0 && data[0] == '{') {
      set.ApplyFile(cmx::fuzz::WriteInput("config.json", data, size));
    } else {
      std::istringstream lines(std::string(reinterpret_cast<const char*>(data), size));
      for (std::string line; std::getline(lines, line);) set.Set(line);
    }
    set.Check();
    set.ToJson().dump();
    input.ToOpenOptions();
  } catch (const std::exception&) {
  }
  return 0;
}
