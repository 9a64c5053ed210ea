#include "eval/report_rows.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "core/fs.h"
#include "core/json_read.h"
#include "core/log.h"
#include "core/run_folder.h"
#include "eval/json_path.h"
#include "eval/report.h"

namespace cmx {

namespace fs = std::filesystem;

namespace {

double D(const Json& v) { return v.is_number() ? v.get<double>() : NAN; }

std::string Text(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Scene identity: metrics.json, else RUN/result.json, else the SEQ's scene copy.
void FillIdentity(ReportRow& r, const Json& m, const Json& result) {
  r.scene = Text(At(m, {"scene"}));
  r.noise = Text(At(m, {"noise"}));
  r.seed = Text(At(m, {"seed"}));
  if (!r.scene.empty() && !r.noise.empty() && !r.seed.empty()) return;
  Json scene = Json::object();
  try {
    std::string seq = Text(At(m, {"sequence"}));
    if (seq.empty()) seq = Text(At(result, {"sequence", "folder"}));
    for (const std::string& f : {seq + "/scene.json", seq + "/groundtruth/scene.json"})
      if (!seq.empty() && PathExists(f)) {
        scene = ReadJsonFile(f);
        break;
      }
  } catch (const std::exception& e) {
    LogWarning(std::string("report: ") + e.what());
  }
  if (r.scene.empty()) r.scene = Text(At(scene, {"name"}));
  if (r.scene.empty()) r.scene = Text(At(result, {"scene"}));
  if (r.noise.empty()) r.noise = Text(At(scene, {"noise"}));
  if (r.seed.empty()) r.seed = Text(At(scene, {"seed"}));
  if (r.scene.empty()) r.scene = "?";
  if (r.noise.empty()) r.noise = "?";
  if (r.seed.empty()) r.seed = "?";
}

void Flatten(const Json& j, const std::string& prefix, std::map<std::string, std::string>& out) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) Flatten(v, prefix.empty() ? k : prefix + "." + k, out);
    return;
  }
  out[prefix] = Text(j);
}

// Parameters that identify a run rather than configure the method are never sweep axes.
bool IsIdentityKey(const std::string& k) {
  for (const char* s : {"seed", "folder", "path", "file", "out", "threads", "verbose", "memory"})
    if (k.find(s) != std::string::npos) return true;
  return false;
}

std::string Slug(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '.') ? c : '_';
  while (!o.empty() && (o.front() == '_' || o.front() == '.')) o.erase(o.begin());
  return o.empty() ? "run" : o;
}

}  // namespace

const std::vector<ReportColumn>& ReportColumns() {
  static const std::vector<ReportColumn> c = {
      {"targets_met", "targets met", true},
      {"detected", "detected", true},
      {"onset_err_frames", "onset err [fr]", true},
      {"offset_err_frames", "offset err [fr]", true},
      {"onset_err_ms", "onset err [ms]", false},
      {"contact_err_mm", "contact err [mm]", false},
      {"seg_iou", "seg IoU", false},
      {"rot_err_deg", "rot err [deg]", false},
      {"trans_err_mm", "trans err [mm]", false},
      {"rot_med_deg", "rot err median [deg]", false},
      {"trans_med_mm", "trans err median [mm]", false},
      {"add_mm", "ADD [mm]", false},
      {"adds_mm", "ADD-S [mm]", false},
      {"bop_recall", "recall ADD<0.1d", false},
      {"false_interactions", "false int.", true},
      {"actor_iou", "actor IoU", false},
      {"epe_all_mm", "EPE all [mm]", false},
      {"epe_all_med_mm", "EPE all median [mm]", false},
      {"epe_actor_mm", "EPE actor [mm]", false},
      {"epe_background_mm", "EPE bg [mm]", false},
      {"epe_object_mm", "EPE obj [mm]", false},
      {"runtime_s", "time [s]", false},
      {"fps", "fps", false},
      {"peak_rss_mb", "peak RSS [MB]", false},
  };
  return c;
}

int ReportColumnIndex(const std::string& name) {
  const auto& cols = ReportColumns();
  for (size_t i = 0; i < cols.size(); ++i)
    if (cols[i].name == name) return static_cast<int>(i);
  return -1;
}

bool HigherIsBetter(const std::string& c) {
  return c == "targets_met" || c == "detected" || c == "seg_iou" || c == "bop_recall" || c == "actor_iou" || c == "fps";
}

std::vector<std::pair<std::string, double>> HeadlineMetrics(const Json& m) {
  std::vector<double> det, on, off, on_ms, cerr, iou, rot, tra, rot_med, tra_med, add, adds, rec;
  for (const Json& it : m.value("interactions", Json::array())) {
    const bool d = it.value("detected", false);
    det.push_back(d ? 1.0 : 0.0);
    iou.push_back(D(At(it, {"segmentation_iou"})));
    rec.push_back(D(At(it, {"bop_recall"})));
    if (!d) continue;
    on.push_back(D(At(it, {"onset_error_frames"})));
    off.push_back(D(At(it, {"offset_error_frames"})));
    on_ms.push_back(D(At(it, {"onset_error_ms"})));
    cerr.push_back(D(At(it, {"contact_point_error_mm", "mean"})));
    rot.push_back(D(At(it, {"rotation_error_deg", "mean"})));
    tra.push_back(D(At(it, {"translation_error_mm", "mean"})));
    rot_med.push_back(D(At(it, {"rotation_error_deg", "median"})));
    tra_med.push_back(D(At(it, {"translation_error_mm", "median"})));
    add.push_back(D(At(it, {"add_mm", "mean"})));
    adds.push_back(D(At(it, {"adds_mm", "mean"})));
  }
  return {
      {"detected", MeanFinite(det)},
      {"onset_err_frames", MeanFinite(on)},
      {"offset_err_frames", MeanFinite(off)},
      {"onset_err_ms", MeanFinite(on_ms)},
      {"contact_err_mm", MeanFinite(cerr)},
      {"seg_iou", MeanFinite(iou)},
      {"rot_err_deg", MeanFinite(rot)},
      {"trans_err_mm", MeanFinite(tra)},
      {"rot_med_deg", MeanFinite(rot_med)},
      {"trans_med_mm", MeanFinite(tra_med)},
      {"add_mm", MeanFinite(add)},
      {"adds_mm", MeanFinite(adds)},
      {"bop_recall", MeanFinite(rec)},
      {"false_interactions", D(At(m, {"false_interactions"}))},
      {"actor_iou", D(At(m, {"actor_iou"}))},
      {"epe_all_mm", D(At(m, {"tracking_epe_mm", "all", "mean"}))},
      {"epe_all_med_mm", D(At(m, {"tracking_epe_mm", "all", "median"}))},
      {"epe_actor_mm", D(At(m, {"tracking_epe_mm", "actor", "mean"}))},
      {"epe_background_mm", D(At(m, {"tracking_epe_mm", "background", "mean"}))},
      {"epe_object_mm", D(At(m, {"tracking_epe_mm", "object", "mean"}))},
      {"runtime_s", D(At(m, {"runtime_s", "total"}))},
      {"fps", D(At(m, {"fps"}))},
      {"peak_rss_mb", D(At(m, {"peak_rss_mb"}))},
  };
}

double ReportRow::value(const std::string& column) const {
  const int c = ReportColumnIndex(column);
  return c < 0 ? NAN : values[static_cast<size_t>(c)];
}

std::string ReportRow::param(const std::string& key) const {
  const auto it = params.find(key);
  return it == params.end() ? std::string("-") : it->second;
}

std::vector<ReportRow> LoadReportRows(const std::vector<std::string>& dirs) {
  if (dirs.empty()) throw std::runtime_error("report: no folders given");
  const std::vector<std::string> metric_files = FindMetricsFiles(dirs);
  if (metric_files.empty()) {
    std::string list;
    for (const auto& d : dirs) list += (list.empty() ? "" : ", ") + d;
    throw std::runtime_error("no metrics.json under " + list + ": run `cmx eval SEQ/ RUN/` first");
  }
  const auto& cols = ReportColumns();
  std::vector<ReportRow> rows;
  for (const std::string& file : metric_files) {
    const Json m = ReadJsonFile(file);
    if (!m.is_object() || !m.contains("interactions") || !m.contains("tracking_epe_mm"))
      throw std::runtime_error(file + ": not a cmx metrics.json (missing \"interactions\" / \"tracking_epe_mm\")");
    ReportRow r;
    r.file = file;
    r.run = fs::path(file).parent_path().string();
    if (r.run.empty()) r.run = ".";
    Json result = Json::object();
    const std::string result_file = r.run + "/" + run_file::kResult;
    try {
      if (PathExists(result_file)) result = ReadJsonFile(result_file);
    } catch (const std::exception& e) {
      LogWarning(std::string("report: ") + e.what());
    }
    FillIdentity(r, m, result);
    Flatten(m.value("parameters", Json::object()), "", r.params);
    r.targets = CheckTargets(m, TargetLimitsFor(r.noise));
    const auto head = HeadlineMetrics(m);
    for (const ReportColumn& c : cols) {
      double v = c.name == std::string("targets_met") ? (r.targets.all() ? 1.0 : 0.0) : NAN;
      for (const auto& [k, x] : head)
        if (k == c.name) v = x;
      r.values.push_back(v);
    }
    const Json& w = At(result, {"camera", "width"});
    const Json& h = At(result, {"camera", "height"});
    if (w.is_number_integer() && h.is_number_integer()) r.image = std::to_string(w.get<int>()) + "x" + std::to_string(h.get<int>());
    r.run_commit = Text(At(m, {"run_commit"}));
    if (r.run_commit.empty()) r.run_commit = Text(At(result, {"commit"}));
    const std::string ff = r.run + "/metrics_frames.json";
    if (PathExists(ff)) r.frames_file = ff;
    rows.push_back(std::move(r));
  }
  // Runs are named by their path below the folder they share (never a machine's absolute path).
  fs::path common = fs::path(rows.front().run).lexically_normal();
  for (const ReportRow& r : rows) {
    const fs::path p = fs::path(r.run).lexically_normal();
    fs::path c;
    auto a = common.begin(), b = p.begin();
    for (; a != common.end() && b != p.end() && *a == *b; ++a, ++b) c /= *a;
    common = c;
  }
  std::set<std::string> slugs;
  for (ReportRow& r : rows) {
    std::string rel = fs::path(r.run).lexically_normal().lexically_relative(common).string();
    if (rel.empty() || rel == ".") rel = r.scene + "_" + r.noise + "_s" + r.seed;
    r.run = rel;
    std::string slug = Slug(rel);
    for (int i = 2; slugs.count(slug); ++i) slug = Slug(rel) + "_" + std::to_string(i);
    slugs.insert(slug);
    r.slug = slug;
  }
  return rows;
}

void FillMissingParameters(std::vector<ReportRow>& rows, const Json& defaults) {
  std::map<std::string, std::string> flat;
  Flatten(defaults, "", flat);
  for (ReportRow& r : rows)
    for (const auto& [k, v] : flat) r.params.emplace(k, v);  // keeps the run's own value
}

std::vector<std::string> SweepAxesOf(const std::vector<ReportRow>& rows) {
  std::set<std::string> all_keys;
  for (const ReportRow& r : rows)
    for (const auto& [k, v] : r.params) all_keys.insert(k);
  std::vector<std::string> axes;
  for (const std::string& k : all_keys) {
    if (IsIdentityKey(k)) continue;
    std::set<std::string> vals;
    for (const ReportRow& r : rows) vals.insert(r.param(k));
    if (vals.size() > 1) axes.push_back(k);
  }
  return axes;
}

double MeanFinite(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (double x : v)
    if (std::isfinite(x)) s += x, ++n;
  return n ? s / n : NAN;
}

std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  std::string s = buf;
  if (s == "-0" || s.find_first_not_of("-0.") == std::string::npos) s = s[0] == '-' ? s.substr(1) : s;  // no "-0.000"
  return s;
}

bool LessNatural(const std::string& a, const std::string& b) {
  char* ea = nullptr;
  char* eb = nullptr;
  const double x = std::strtod(a.c_str(), &ea), y = std::strtod(b.c_str(), &eb);
  const bool na = !a.empty() && *ea == '\0', nb = !b.empty() && *eb == '\0';
  if (na && nb && x != y) return x < y;
  if (na != nb) return na;
  return a < b;
}

bool SameParameterValue(const std::string& a, const std::string& b) {
  char* ea = nullptr;
  char* eb = nullptr;
  const double x = std::strtod(a.c_str(), &ea), y = std::strtod(b.c_str(), &eb);
  if (!a.empty() && !b.empty() && *ea == '\0' && *eb == '\0') return x == y;
  return a == b;
}

}  // namespace cmx
