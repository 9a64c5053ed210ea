#include "eval/sweep.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "core/fs.h"
#include "core/json_read.h"
#include "core/log.h"
#include "core/run_folder.h"
#include "eval/metrics.h"

#ifndef CMX_BUILD_TYPE
#define CMX_BUILD_TYPE "unknown"
#endif

namespace cmx {

namespace fs = std::filesystem;

SweepAxis ParseGridArgument(const std::string& text) {
  const size_t eq = text.find('=');
  auto bad = [&](const std::string& why) {
    return std::invalid_argument("--grid \"" + text + "\": " + why + " (expected stage.key=v1,v2,...)");
  };
  if (eq == std::string::npos) throw bad("no '='");
  SweepAxis a;
  a.key = text.substr(0, eq);
  if (a.key.empty()) throw bad("empty key");
  if (a.key.find('.') == std::string::npos || a.key.front() == '.' || a.key.back() == '.') throw bad("the key needs a stage");
  std::string rest = text.substr(eq + 1), v;
  std::stringstream ss(rest);
  while (std::getline(ss, v, ',')) {
    if (v.empty()) throw bad("empty value");
    if (std::find(a.values.begin(), a.values.end(), v) != a.values.end()) throw bad("duplicate value " + v);
    a.values.push_back(v);
  }
  if (rest.empty() || rest.back() == ',') throw bad("empty value");
  if (a.values.empty()) throw bad("no values");
  return a;
}

namespace {

std::string Stem(const std::string& path) { return fs::path(path).stem().string(); }

std::string SafeName(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '+') ? c : '_';
  return o;
}

// Short key names for folders ("nonrigid.stiffness_weight" -> "stiffness_weight") unless two
// axes end the same way.
std::vector<std::string> ShortKeys(const std::vector<SweepAxis>& axes) {
  std::vector<std::string> s;
  for (const auto& a : axes) s.push_back(a.key.substr(a.key.find_last_of('.') + 1));
  for (size_t i = 0; i < s.size(); ++i)
    for (size_t j = 0; j < s.size(); ++j)
      if (i != j && s[i] == s[j]) {
        s[i] = axes[i].key;
        s[j] = axes[j].key;
      }
  return s;
}

void BuildCommands(SweepCell& c, const std::string& seq_dir, const SweepOptions& o) {
  const std::string T = std::to_string(o.threads);
  c.synth_cmd = {o.cmx, "synth", c.scene_file, "--out", seq_dir, "--threads", T};
  c.run_cmd = {o.cmx, "run", seq_dir, "--out", c.run_dir, "--threads", T};
  for (const auto& s : o.synth_sets) c.synth_cmd.insert(c.synth_cmd.end(), {"--set", s});
  for (const auto& s : o.run_sets) c.run_cmd.insert(c.run_cmd.end(), {"--set", s});
  for (const auto& [k, v] : c.assignment) {
    auto& cmd = k.rfind("scene.", 0) == 0 ? c.synth_cmd : c.run_cmd;
    cmd.insert(cmd.end(), {"--set", k + "=" + v});
  }
  c.eval_cmd = {o.cmx, "eval", seq_dir, c.run_dir};
}

}  // namespace

std::vector<SweepCell> PlanSweep(const std::vector<std::string>& scene_files, const std::vector<SweepAxis>& axes, const SweepOptions& o) {
  if (scene_files.empty()) throw std::invalid_argument("sweep: no scene files given");
  if (o.threads < 1) throw std::invalid_argument("sweep: threads must be >= 1 (got " + std::to_string(o.threads) + ")");
  std::set<std::string> keys;
  for (const auto& a : axes)
    if (!keys.insert(a.key).second) throw std::invalid_argument("sweep: --grid " + a.key + " given twice");
  const std::vector<std::string> short_keys = ShortKeys(axes);
  size_t n = 1;
  for (const auto& a : axes) n *= a.values.size();

  std::vector<SweepCell> cells;
  std::set<std::string> dirs;
  for (const std::string& scene : scene_files) {
    for (size_t idx = 0; idx < n; ++idx) {
      SweepCell c;
      c.scene_file = scene;
      c.scene = Stem(scene);
      // Mixed-radix digits of idx, the first axis the most significant (varies slowest).
      size_t rem = idx;
      std::vector<size_t> digit(axes.size());
      for (size_t k = axes.size(); k-- > 0;) {
        digit[k] = rem % axes[k].values.size();
        rem /= axes[k].values.size();
      }
      std::string name, seq_name;
      for (size_t k = 0; k < axes.size(); ++k) {
        const std::string& v = axes[k].values[digit[k]];
        c.assignment.emplace_back(axes[k].key, v);
        const std::string part = SafeName(short_keys[k] + "-" + v);
        name += (name.empty() ? "" : "_") + part;
        if (axes[k].key.rfind("scene.", 0) == 0) seq_name += (seq_name.empty() ? "" : "_") + part;
      }
      c.name = name.empty() ? "default" : name;
      c.dir = o.out_dir + "/" + SafeName(c.scene) + "/" + c.name;
      if (!dirs.insert(c.dir).second) throw std::invalid_argument("sweep: two cells map to the folder " + c.dir + " (scene files with the same name?)");
      c.run_dir = c.dir + "/run";
      c.seq_key = scene + "|" + seq_name;
      c.seq_dir = o.out_dir + "/" + SafeName(c.scene) + "/seq" + (seq_name.empty() ? "" : "_" + seq_name);
      BuildCommands(c, c.seq_dir, o);
      cells.push_back(std::move(c));
    }
  }
  return cells;
}

std::string ShellQuote(const std::string& a) {
  if (!a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-+=./,:@%") == std::string::npos) return a;
  std::string q = "'";
  for (char c : a) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string CellJobLine(const SweepCell& cell, const SweepOptions& o) {
  auto join = [](const std::vector<std::string>& argv) {
    std::string s;
    for (const auto& a : argv) s += (s.empty() ? "" : " ") + ShellQuote(a);
    return s;
  };
  SweepCell c = cell;
  std::string synth;
  if (o.keep_sequences) {
    // One SEQ per scene (and scene parameters), made by whichever cell gets there first.
    const std::string check = "test -e " + ShellQuote(c.seq_dir + "/groundtruth/interactions.json");
    synth = "flock " + ShellQuote(c.seq_dir + ".lock") + " sh -c " + ShellQuote(check + " || " + join(c.synth_cmd));
  } else {
    BuildCommands(c, c.dir + "/seq", o);
    synth = join(c.synth_cmd);
  }
  std::string steps = synth + " && " + join(c.run_cmd) + " && " + join(c.eval_cmd);
  if (!o.keep_sequences) steps += " && rm -rf " + ShellQuote(c.dir + "/seq");
  const std::string log = ShellQuote(c.dir + "/log.txt");
  std::string line = "mkdir -p " + ShellQuote(c.dir) + " && ";
  if (!o.force) line += "{ test -e " + ShellQuote(c.run_dir + "/metrics.json") + " || ";
  line += "{ set -x; " + steps + "; } >> " + log + " 2>&1";  // the log shows each command
  if (!o.force) line += "; }";
  return line;
}

bool CellScored(const SweepCell& cell) { return PathExists(cell.run_dir + "/metrics.json"); }

int WriteJobsFile(const std::string& path, const std::vector<SweepCell>& cells, const SweepOptions& o) {
  std::string text;
  for (const SweepCell& c : cells) text += CellJobLine(c, o) + "\n";
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  WriteTextFile(path, text);
  return static_cast<int>(cells.size());
}

int RunProcess(const std::vector<std::string>& argv, const std::string& log_file) {
  if (argv.empty()) throw std::invalid_argument("RunProcess: empty command");
  const fs::path parent = fs::path(log_file).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  const int fd = ::open(log_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) throw std::runtime_error(log_file + ": cannot open for writing");
  {
    std::string line = "$";
    for (const auto& a : argv) line += " " + ShellQuote(a);
    line += "\n";
    (void)!::write(fd, line.data(), line.size());
  }
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fd);
    throw std::runtime_error("RunProcess: fork failed");
  }
  if (pid == 0) {
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::close(fd);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execvp(args[0], args.data());
    const std::string msg = "cannot execute " + argv[0] + "\n";
    (void)!::write(2, msg.data(), msg.size());
    ::_exit(127);
  }
  ::close(fd);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw std::runtime_error("RunProcess: waitpid failed");
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

Json BenchContext(int threads) {
  Json c = Json::object();
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof(date), "%Y-%m-%dT%H:%M:%S%z", std::localtime(&now));
  c["date"] = date;
  char host[256] = {0};
  ::gethostname(host, sizeof(host) - 1);
  c["host_name"] = host;
  std::string model;
  double mhz = 0;
  std::ifstream cpu("/proc/cpuinfo");
  for (std::string line; std::getline(cpu, line);) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = line.substr(0, line.find_last_not_of(" \t", colon - 1) + 1);
    const std::string val = colon + 2 <= line.size() ? line.substr(colon + 2) : "";
    if (key == "model name" && model.empty()) model = val;
    if (key == "cpu MHz" && mhz == 0) mhz = std::atof(val.c_str());
  }
  c["cpu_model"] = model;
  c["num_cpus"] = static_cast<int>(std::thread::hardware_concurrency());
  c["mhz_per_cpu"] = static_cast<int>(std::lround(mhz));
  double load[3] = {0, 0, 0};
  if (::getloadavg(load, 3) == 3) c["load_avg"] = {load[0], load[1], load[2]};
  c["threads"] = threads;
  c["library_build_type"] = CMX_BUILD_TYPE;
  c["cmx_version"] = CmxVersion();
  c["cmx_commit"] = CmxGitCommit();
  return c;
}

Json SummarizeBenchRuns(const std::vector<std::pair<std::string, std::vector<std::string>>>& runs, int threads) {
  Json out = Json::object();
  out["context"] = BenchContext(threads);
  Json list = Json::array();
  for (const auto& [scene, dirs] : runs) {
    std::vector<double> total, fps, rss;
    std::map<std::string, std::vector<double>> stages;
    int frames = 0;
    for (const std::string& d : dirs) {
      const Json r = ReadJsonFile(d + "/" + run_file::kResult);
      double t = 0;
      if (r.contains("stage_seconds") && r["stage_seconds"].is_object())
        for (const auto& [k, v] : r["stage_seconds"].items())
          if (v.is_number()) {
            stages[k].push_back(v.get<double>());
            t += v.get<double>();
          }
      if (r.contains("total_seconds") && r["total_seconds"].is_number()) t = r["total_seconds"].get<double>();
      total.push_back(t);
      frames = r.contains("sequence")
                   ? static_cast<int>(JsonIntegerOr(r["sequence"], "frames", 0, 0, kMaxFrameCount, d + "/" + run_file::kResult, "sequence"))
                   : 0;
      if (t > 0 && frames > 0) fps.push_back(frames / t);
      if (r.contains("peak_rss_mb") && r["peak_rss_mb"].is_number()) rss.push_back(r["peak_rss_mb"].get<double>());
    }
    const std::string run_name = "e2e/" + scene + "/threads:" + std::to_string(threads);
    Json b = Json::object();
    b["name"] = run_name + "_median";
    b["run_name"] = run_name;
    b["run_type"] = "aggregate";
    b["aggregate_name"] = "median";
    b["repetitions"] = static_cast<int>(dirs.size());
    b["threads"] = threads;
    b["iterations"] = 1;
    b["real_time"] = Summarize(total).median;
    b["cpu_time"] = Summarize(total).median;  // wall time of the whole run (the processes are separate)
    b["time_unit"] = "s";
    b["frames"] = frames;
    b["fps"] = fps.empty() ? Json(nullptr) : Json(Summarize(fps).median);
    b["peak_rss_mb"] = rss.empty() ? Json(nullptr) : Json(Summarize(rss).median);
    for (const auto& [k, v] : stages) b["stage_" + k + "_s"] = Summarize(v).median;
    b["total_s_min"] = Summarize(total).count ? *std::min_element(total.begin(), total.end()) : 0.0;
    b["total_s_max"] = Summarize(total).max;
    list.push_back(b);
  }
  out["benchmarks"] = list;
  return out;
}

}  // namespace cmx
