#include "eval/report.h"
#include "eval/json_path.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/check.h"
#include "core/fs.h"
#include "core/image_io.h"
#include "core/log.h"
#include "core/run_folder.h"
#include "eval/plot.h"

namespace cmx {

void ReportOptions::Check() const {
  if (out_dir.empty()) throw std::invalid_argument("report.out_dir must not be empty");
  if (name.empty() || name.find('/') != std::string::npos) throw std::invalid_argument("report.name must be a file stem without '/' (got \"" + name + "\")");
  CheckRange("report.decimals", decimals, 0, 9);
}

namespace fs = std::filesystem;

std::vector<std::string> FindMetricsFiles(const std::vector<std::string>& dirs) {
  std::set<std::string> found;
  for (const std::string& d : dirs) {
    std::error_code ec;
    if (fs::is_regular_file(d, ec)) {
      found.insert(fs::path(d).lexically_normal().string());
      continue;
    }
    if (!fs::is_directory(d, ec)) throw std::runtime_error(d + ": no such folder");
    for (auto it = fs::recursive_directory_iterator(d, fs::directory_options::skip_permission_denied, ec); it != fs::recursive_directory_iterator();
         it.increment(ec)) {
      if (ec) break;
      if (it->is_regular_file(ec) && it->path().filename() == "metrics.json") found.insert(it->path().lexically_normal().string());
    }
  }
  return {found.begin(), found.end()};
}

namespace {

double D(const Json& v) { return v.is_number() ? v.get<double>() : NAN; }

double MeanFinite(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (double x : v)
    if (std::isfinite(x)) s += x, ++n;
  return n ? s / n : NAN;
}

struct Column {
  const char* name;
  const char* header;  // Markdown header with unit
};
const std::vector<Column>& Columns() {
  static const std::vector<Column> c = {
      {"detected", "detected"},
      {"onset_err_frames", "onset err [fr]"},
      {"offset_err_frames", "offset err [fr]"},
      {"onset_err_ms", "onset err [ms]"},
      {"contact_err_mm", "contact err [mm]"},
      {"seg_iou", "seg IoU"},
      {"rot_err_deg", "rot err [deg]"},
      {"trans_err_mm", "trans err [mm]"},
      {"rot_med_deg", "rot err median [deg]"},
      {"trans_med_mm", "trans err median [mm]"},
      {"add_mm", "ADD [mm]"},
      {"bop_recall", "recall ADD<0.1d"},
      {"false_interactions", "false int."},
      {"actor_iou", "actor IoU"},
      {"epe_all_mm", "EPE all [mm]"},
      {"epe_all_med_mm", "EPE all median [mm]"},
      {"epe_actor_mm", "EPE actor [mm]"},
      {"epe_background_mm", "EPE bg [mm]"},
      {"epe_object_mm", "EPE obj [mm]"},
      {"runtime_s", "time [s]"},
      {"fps", "fps"},
      {"peak_rss_mb", "peak RSS [MB]"},
  };
  return c;
}

}  // namespace

bool HigherIsBetter(const std::string& c) {
  return c == "detected" || c == "seg_iou" || c == "bop_recall" || c == "actor_iou" || c == "fps";
}

std::vector<std::pair<std::string, double>> HeadlineMetrics(const Json& m) {
  std::vector<double> det, on, off, on_ms, cerr, iou, rot, tra, rot_med, tra_med, add, rec;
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

namespace {

struct Row {
  std::string file, run, scene, noise, seed;
  std::map<std::string, std::string> params;  // flattened "stage.key" -> value text
  std::vector<double> values;                 // per Columns()
  std::string frames_file;                    // metrics_frames.json next to metrics.json, if any
  std::string slug;
};

std::string Text(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Scene identity: metrics.json, else RUN/result.json, else the SEQ's scene copy.
void FillIdentity(Row& r, const Json& m) {
  r.scene = Text(At(m, {"scene"}));
  r.noise = Text(At(m, {"noise"}));
  r.seed = Text(At(m, {"seed"}));
  if (!r.scene.empty() && !r.noise.empty() && !r.seed.empty()) return;
  Json result = Json::object(), scene = Json::object();
  const std::string result_file = r.run + "/" + run_file::kResult;
  try {
    if (PathExists(result_file)) result = ReadJsonFile(result_file);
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
  for (const char* s : {"seed", "folder", "path", "file", "out", "threads", "verbose"})
    if (k.find(s) != std::string::npos) return true;
  return false;
}

std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  std::string s = buf;
  if (s == "-0" || s.find_first_not_of("-0.") == std::string::npos) s = s[0] == '-' ? s.substr(1) : s;  // no "-0.000"
  return s;
}
Json Rounded(double v, int decimals) {
  if (!std::isfinite(v)) return nullptr;
  return std::stod(Fixed(v, decimals));
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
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

std::string Slug(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '.') ? c : '_';
  while (!o.empty() && (o.front() == '_' || o.front() == '.')) o.erase(o.begin());
  return o.empty() ? "run" : o;
}

std::array<uint8_t, 3> Palette(size_t i) {
  static const std::array<uint8_t, 3> p[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44}, {214, 39, 40}, {148, 103, 189}, {140, 86, 75}};
  return p[i % 6];
}

std::vector<double> Series(const Json& j) {
  std::vector<double> v;
  if (j.is_array())
    for (const Json& x : j) v.push_back(x.is_number() ? x.get<double>() : NAN);
  return v;
}

void WriteRunPlots(const Row& r, const std::string& dir, std::vector<std::string>& files) {
  const Json f = ReadJsonFile(r.frames_file);
  const std::string title = r.scene + " / " + r.noise + " / seed " + r.seed;
  std::vector<std::pair<double, double>> truth, detected;
  // Inclusive frame intervals [a, b] cover the frames' full width: a - 0.5 .. b + 0.5.
  for (const Json& iv : f.value("true_intervals", Json::array())) truth.emplace_back(iv[0].get<double>() - 0.5, iv[1].get<double>() + 0.5);
  for (const Json& iv : f.value("detected_intervals", Json::array())) detected.emplace_back(iv[0].get<double>() - 0.5, iv[1].get<double>() + 0.5);

  // Per-frame pose error of every interaction.
  PlotPanel rot{title + ": rotation error per frame", "frame", "rotation error [deg]", {}, truth, detected, {}, true};
  PlotPanel tra{"translation error per frame", "frame", "translation error [mm]", {}, truth, detected, {}, true};
  PlotPanel add{"ADD per frame", "frame", "ADD [mm]", {}, truth, detected, {}, true};
  size_t k = 0;
  for (const Json& it : f.value("interactions", Json::array())) {
    const std::vector<double> x = Series(it.value("pose_frames", Json::array()));
    const std::string name = "int. " + std::to_string(k + 1) + " " + it.value("object", std::string());
    rot.series.push_back({name, x, Series(it.value("rotation_error_deg", Json::array())), Palette(k)});
    tra.series.push_back({name, x, Series(it.value("translation_error_mm", Json::array())), Palette(k)});
    add.series.push_back({name, x, Series(it.value("add_mm", Json::array())), Palette(k)});
    ++k;
  }
  const std::string pose_png = dir + "/" + r.slug + "_pose.png";
  WriteColorPng(pose_png, RenderLinePlot({rot, tra, add}));
  files.push_back(pose_png);

  // Contact distance over time with the true interval shaded; tracking EPE per frame.
  const std::vector<double> frames = Series(f.value("frames", Json::array()));
  PlotPanel cd{title + ": actor-to-scene distance", "frame", "distance [mm]", {}, truth, detected, {}, true};
  cd.series.push_back({"run", frames, Series(At(f, {"contact_distance_mm", "estimated"})), Palette(0)});
  cd.series.push_back({"true", frames, Series(At(f, {"contact_distance_mm", "true"})), Palette(2)});
  if (At(f, {"contact_threshold_mm"}).is_number()) cd.h_lines.push_back(At(f, {"contact_threshold_mm"}).get<double>());
  PlotPanel epe{"tracking end-point error per frame (mean)", "frame", "EPE [mm]", {}, truth, {}, {}, true};
  size_t c = 0;
  for (const char* cls : {"all", "actor", "background", "object"})
    epe.series.push_back({cls, frames, Series(At(f, {"tracking_epe_mm", cls})), Palette(c++)});
  const std::string contact_png = dir + "/" + r.slug + "_contact.png";
  WriteColorPng(contact_png, RenderLinePlot({cd, epe}));
  files.push_back(contact_png);
}

}  // namespace

namespace {

// Every metrics.json under the folders as a table row; a clear error when there is none.
std::vector<Row> LoadRows(const std::vector<std::string>& dirs) {
  if (dirs.empty()) throw std::runtime_error("report: no folders given");
  const std::vector<std::string> metric_files = FindMetricsFiles(dirs);
  if (metric_files.empty()) {
    std::string list;
    for (const auto& d : dirs) list += (list.empty() ? "" : ", ") + d;
    throw std::runtime_error("no metrics.json under " + list + ": run `cmx eval SEQ/ RUN/` first");
  }
  const auto& cols = Columns();
  std::vector<Row> rows;
  std::set<std::string> slugs;
  for (const std::string& file : metric_files) {
    const Json m = ReadJsonFile(file);
    if (!m.is_object() || !m.contains("interactions") || !m.contains("tracking_epe_mm"))
      throw std::runtime_error(file + ": not a cmx metrics.json (missing \"interactions\" / \"tracking_epe_mm\")");
    Row r;
    r.file = file;
    r.run = fs::path(file).parent_path().string();
    if (r.run.empty()) r.run = ".";
    FillIdentity(r, m);
    Flatten(m.value("parameters", Json::object()), "", r.params);
    const auto head = HeadlineMetrics(m);
    for (const Column& c : cols) {
      double v = NAN;
      for (const auto& [k, x] : head)
        if (k == c.name) v = x;
      r.values.push_back(v);
    }
    const std::string ff = r.run + "/metrics_frames.json";
    if (PathExists(ff)) r.frames_file = ff;
    std::string slug = Slug(r.run);
    for (int i = 2; slugs.count(slug); ++i) slug = Slug(r.run) + "_" + std::to_string(i);
    slugs.insert(slug);
    r.slug = slug;
    rows.push_back(std::move(r));
  }
  return rows;
}

}  // namespace

ReportResult WriteReport(const std::vector<std::string>& dirs, const ReportOptions& options) {
  options.Check();
  const auto& cols = Columns();
  std::vector<Row> rows = LoadRows(dirs);

  // Sweep axes: parameters whose value differs between runs.
  std::set<std::string> all_keys;
  for (const Row& r : rows)
    for (const auto& [k, v] : r.params) all_keys.insert(k);
  std::vector<std::string> axes;
  for (const std::string& k : all_keys) {
    if (IsIdentityKey(k)) continue;
    std::set<std::string> vals;
    for (const Row& r : rows) vals.insert(r.params.count(k) ? r.params.at(k) : "-");
    if (vals.size() > 1) axes.push_back(k);
  }
  auto param = [&](const Row& r, const std::string& k) { return r.params.count(k) ? r.params.at(k) : std::string("-"); };
  std::sort(rows.begin(), rows.end(), [&](const Row& a, const Row& b) {
    if (a.scene != b.scene) return a.scene < b.scene;
    if (a.noise != b.noise) return a.noise < b.noise;
    for (const auto& k : axes)
      if (param(a, k) != param(b, k)) return LessNatural(param(a, k), param(b, k));
    if (a.seed != b.seed) return LessNatural(a.seed, b.seed);
    return a.run < b.run;
  });

  // Table rows: every run, then after each group (scene, noise, parameters) its mean over seeds.
  struct Line {
    std::vector<std::string> id;  // scene, noise, axes..., seed, run
    std::vector<double> values;
    bool mean = false;
  };
  std::vector<Line> lines;
  const int dec = options.decimals;
  for (size_t i = 0; i < rows.size();) {
    size_t j = i;
    auto same_group = [&](const Row& a, const Row& b) {
      if (a.scene != b.scene || a.noise != b.noise) return false;
      for (const auto& k : axes)
        if (param(a, k) != param(b, k)) return false;
      return true;
    };
    while (j < rows.size() && same_group(rows[i], rows[j])) ++j;
    for (size_t k = i; k < j; ++k) {
      Line l;
      l.id = {rows[k].scene, rows[k].noise};
      for (const auto& a : axes) l.id.push_back(param(rows[k], a));
      l.id.push_back(rows[k].seed);
      l.id.push_back(rows[k].run);
      l.values = rows[k].values;
      lines.push_back(l);
    }
    if (j - i < 2) {  // a single seed: its mean row would repeat it
      i = j;
      continue;
    }
    Line mean;
    mean.mean = true;
    mean.id = {rows[i].scene, rows[i].noise};
    for (const auto& a : axes) mean.id.push_back(param(rows[i], a));
    mean.id.push_back("mean (" + std::to_string(j - i) + ")");
    mean.id.push_back("");
    for (size_t c = 0; c < cols.size(); ++c) {
      std::vector<double> v;
      for (size_t k = i; k < j; ++k) v.push_back(rows[k].values[c]);
      mean.values.push_back(MeanFinite(v));
    }
    lines.push_back(mean);
    i = j;
  }

  std::vector<std::string> id_names = {"scene", "noise"};
  for (const auto& a : axes) id_names.push_back(a);
  id_names.push_back("seed");
  id_names.push_back("run");
  const std::string commit = CmxGitCommit();
  const std::string command = options.command.empty() ? "cmx report" : options.command;

  // Best cell per metric (over all scenes, noises and seeds) when the runs form a sweep.
  Json best = Json::array();
  std::map<std::vector<std::string>, std::vector<std::vector<double>>> cells;  // axis values -> per column values
  if (!axes.empty()) {
    for (const Row& r : rows) {
      std::vector<std::string> key;
      for (const auto& a : axes) key.push_back(param(r, a));
      auto& cell = cells[key];
      cell.resize(cols.size());
      for (size_t c = 0; c < cols.size(); ++c) cell[c].push_back(r.values[c]);
    }
    for (size_t c = 0; c < cols.size(); ++c) {
      const std::string name = cols[c].name;
      if (name == "runtime_s" || name == "peak_rss_mb" || name == "onset_err_frames" || name == "offset_err_frames" || name == "onset_err_ms") {
        // Signed errors have no "best" by min/max; runtime is reported, not optimised here.
        if (name != "runtime_s" && name != "peak_rss_mb") continue;
      }
      const bool hi = HigherIsBetter(name);
      const std::vector<std::string>* best_key = nullptr;
      double best_v = NAN;
      for (const auto& [key, vals] : cells) {
        const double v = MeanFinite(vals[c]);
        if (!std::isfinite(v)) continue;
        if (!std::isfinite(best_v) || (hi ? v > best_v : v < best_v)) best_v = v, best_key = &key;
      }
      if (!best_key) continue;
      Json cell = Json::object();
      for (size_t a = 0; a < axes.size(); ++a) cell[axes[a]] = (*best_key)[a];
      best.push_back({{"metric", name}, {"best", hi ? "max" : "min"}, {"value", Rounded(best_v, dec)}, {"cell", cell},
                      {"runs", static_cast<int>(cells.at(*best_key)[c].size())}});
    }
  }

  // Markdown
  std::ostringstream md;
  md << "# cmx results\n\n";
  md << "Command: `" << command << "`  \nCommit: `" << commit << "`  \nRuns: " << rows.size() << "\n\n";
  md << "Interaction metrics are means over the true interactions of a run (errors over detected ones only); "
        "`mean (n)` rows average the n runs above them (seeds). Empty cell = no value.\n\n";
  md << "|";
  for (const auto& n : id_names) md << " " << n << " |";
  for (const Column& c : cols) md << " " << c.header << " |";
  md << "\n|";
  for (size_t i = 0; i < id_names.size(); ++i) md << "---|";
  for (size_t i = 0; i < cols.size(); ++i) md << "---:|";
  md << "\n";
  for (const Line& l : lines) {
    md << "|";
    for (const auto& s : l.id) md << " " << (l.mean && !s.empty() && &s == &l.id[l.id.size() - 2] ? "**" + s + "**" : s) << " |";
    for (double v : l.values) md << " " << (l.mean && std::isfinite(v) ? "**" + Fixed(v, dec) + "**" : Fixed(v, dec)) << " |";
    md << "\n";
  }
  if (!best.empty()) {
    md << "\n## Best cell per metric\n\nSweep axes: ";
    for (size_t a = 0; a < axes.size(); ++a) md << (a ? ", " : "") << "`" << axes[a] << "`";
    md << " (each cell averaged over all scenes, noise models and seeds).\n\n| metric | best | value |";
    for (const auto& a : axes) md << " " << a << " |";
    md << " runs |\n|---|---|---:|";
    for (size_t a = 0; a < axes.size(); ++a) md << "---|";
    md << "---:|\n";
    for (const Json& b : best) {
      md << "| " << b["metric"].get<std::string>() << " | " << b["best"].get<std::string>() << " | "
         << Fixed(b["value"].is_number() ? b["value"].get<double>() : NAN, dec) << " |";
      for (const auto& a : axes) md << " " << b["cell"][a].get<std::string>() << " |";
      md << " " << b["runs"].get<int>() << " |\n";
    }
  }

  // CSV (same rows and numbers)
  std::ostringstream csv;
  csv << "# command: " << command << "\n# commit: " << commit << "\n";
  for (size_t i = 0; i < id_names.size(); ++i) csv << (i ? "," : "") << CsvField(id_names[i]);
  for (const Column& c : cols) csv << "," << c.name;
  csv << "\n";
  for (const Line& l : lines) {
    for (size_t i = 0; i < l.id.size(); ++i) csv << (i ? "," : "") << CsvField(l.id[i]);
    for (double v : l.values) csv << "," << Fixed(v, dec);
    csv << "\n";
  }

  // JSON (same rows and numbers)
  Json table = Json::object();
  table["command"] = command;
  table["commit"] = commit;
  table["runs"] = static_cast<int>(rows.size());
  table["sweep_axes"] = axes;
  Json colnames = Json::array();
  for (const auto& n : id_names) colnames.push_back(n);
  for (const Column& c : cols) colnames.push_back(c.name);
  table["columns"] = colnames;
  Json jrows = Json::array();
  for (const Line& l : lines) {
    Json jr = Json::object();
    for (size_t i = 0; i < l.id.size(); ++i) jr[id_names[i]] = l.id[i];
    for (size_t c = 0; c < cols.size(); ++c) jr[cols[c].name] = Rounded(l.values[c], dec);
    jr["is_mean"] = l.mean;
    jrows.push_back(jr);
  }
  table["rows"] = jrows;
  table["best_cells"] = best;

  ReportResult out;
  out.runs = static_cast<int>(rows.size());
  fs::create_directories(options.out_dir);
  const std::string base = options.out_dir + "/" + options.name;
  WriteTextFile(base + ".md", md.str());
  WriteTextFile(base + ".csv", csv.str());
  WriteJsonFile(base + ".json", table);
  out.files = {base + ".md", base + ".csv", base + ".json"};

  if (options.plots) {
    const std::string pdir = options.out_dir + "/plots";
    fs::create_directories(pdir);
    for (const Row& r : rows) {
      if (r.frames_file.empty()) continue;
      try {
        WriteRunPlots(r, pdir, out.files);
      } catch (const std::exception& e) {
        LogWarning("report: no plots for " + r.run + ": " + e.what());
      }
    }
    // Heat maps of a sweep: first axis across, second down (others averaged), per metric.
    if (!axes.empty()) {
      const std::string ax = axes[0], ay = axes.size() > 1 ? axes[1] : "";
      std::vector<std::string> xs, ys;
      for (const Row& r : rows) {
        if (std::find(xs.begin(), xs.end(), param(r, ax)) == xs.end()) xs.push_back(param(r, ax));
        const std::string y = ay.empty() ? "" : param(r, ay);
        if (std::find(ys.begin(), ys.end(), y) == ys.end()) ys.push_back(y);
      }
      std::sort(xs.begin(), xs.end(), LessNatural);
      std::sort(ys.begin(), ys.end(), LessNatural);
      std::set<std::string> scenes;
      for (const Row& r : rows) scenes.insert(r.scene);
      std::vector<std::string> scopes = {""};
      if (scenes.size() > 1) scopes.insert(scopes.end(), scenes.begin(), scenes.end());
      for (const char* metric : {"add_mm", "rot_err_deg", "trans_err_mm", "seg_iou", "bop_recall", "epe_all_mm"}) {
        size_t c = 0;
        while (c < cols.size() && cols[c].name != std::string(metric)) ++c;
        for (const std::string& scope : scopes) {
          HeatMap hm;
          hm.title = std::string(metric) + " (mean over " + (scope.empty() ? "all runs" : scope) + ")";
          hm.x_label = ax;
          hm.y_label = ay;
          hm.x_ticks = xs;
          hm.y_ticks = ys;
          hm.higher_is_better = HigherIsBetter(metric);
          for (const std::string& y : ys) {
            std::vector<double> rowv;
            for (const std::string& x : xs) {
              std::vector<double> v;
              for (const Row& r : rows)
                if ((scope.empty() || r.scene == scope) && param(r, ax) == x && (ay.empty() || param(r, ay) == y)) v.push_back(r.values[c]);
              rowv.push_back(MeanFinite(v));
            }
            hm.values.push_back(rowv);
          }
          const std::string png = pdir + "/sweep_" + metric + (scope.empty() ? "" : "_" + Slug(scope)) + ".png";
          WriteColorPng(png, RenderHeatMap(hm));
          out.files.push_back(png);
        }
      }
    }
  }
  out.table = table;
  out.markdown = md.str();
  return out;
}

Json CheckRegression(const std::vector<std::string>& dirs, const Json& thresholds, const std::string& source) {
  if (!thresholds.is_object() || !thresholds.contains("checks") || !thresholds["checks"].is_array())
    throw std::runtime_error(source + ": expected {\"checks\": [{\"scene\", \"noise\", \"metric\", \"min\" | \"max\"}, ...]}");
  const std::vector<Row> rows = LoadRows(dirs);
  const auto& cols = Columns();
  Json out = Json::object();
  Json results = Json::array();
  int failed = 0;
  for (size_t k = 0; k < thresholds["checks"].size(); ++k) {
    const Json& c = thresholds["checks"][k];
    const std::string where = source + ": checks[" + std::to_string(k) + "]";
    const std::string metric = c.value("metric", std::string());
    size_t col = 0;
    while (col < cols.size() && cols[col].name != metric) ++col;
    if (col == cols.size()) throw std::runtime_error(where + ": unknown metric \"" + metric + "\" (use a column of cmx report)");
    const bool has_min = c.contains("min"), has_max = c.contains("max");
    if (has_min == has_max) throw std::runtime_error(where + ": give exactly one of \"min\" or \"max\"");
    const double limit = (has_min ? c["min"] : c["max"]).get<double>();
    const std::string scene = c.value("scene", std::string("*")), noise = c.value("noise", std::string("*"));
    int matched = 0;
    for (const Row& r : rows) {
      if ((scene != "*" && r.scene != scene) || (noise != "*" && r.noise != noise)) continue;
      ++matched;
      const double v = r.values[col];
      // No value (e.g. no detection, so no pose error) fails a check: it cannot show it holds.
      const bool ok = std::isfinite(v) && (has_min ? v >= limit : v <= limit);
      Json e = {{"metric", metric}, {"scene", r.scene}, {"noise", r.noise}, {"seed", r.seed}, {"run", r.run},
                {"value", std::isfinite(v) ? Json(v) : Json(nullptr)}, {has_min ? "min" : "max", limit}, {"passed", ok}};
      if (!ok) {
        ++failed;
        e["by"] = std::isfinite(v) ? Json(has_min ? limit - v : v - limit) : Json(nullptr);
      }
      results.push_back(e);
    }
    if (matched == 0) {
      ++failed;
      results.push_back({{"metric", metric}, {"scene", scene}, {"noise", noise}, {"passed", false}, {"error", "no run matches"}});
    }
  }
  out["passed"] = failed == 0;
  out["failed"] = failed;
  out["results"] = results;
  return out;
}

std::string FormatRegression(const Json& r) {
  std::ostringstream s;
  const size_t n = r["results"].size();
  if (r["passed"].get<bool>()) {
    s << "regression check: all " << n << " checks passed\n";
    return s.str();
  }
  s << "regression check: " << r["failed"].get<int>() << " of " << n << " checks FAILED\n";
  s << "| metric | scene | noise | seed | value | limit | by | run |\n|---|---|---|---|---:|---:|---:|---|\n";
  for (const Json& e : r["results"]) {
    if (e["passed"].get<bool>()) continue;
    const std::string limit = e.contains("min") ? ">= " + Fixed(e["min"].get<double>(), 3) : e.contains("max") ? "<= " + Fixed(e["max"].get<double>(), 3) : "";
    s << "| " << e["metric"].get<std::string>() << " | " << e["scene"].get<std::string>() << " | " << e["noise"].get<std::string>() << " | "
      << Text(e.value("seed", Json(""))) << " | "
      << (e.contains("value") && e["value"].is_number() ? Fixed(e["value"].get<double>(), 3) : e.contains("error") ? e["error"].get<std::string>() : "no value")
      << " | " << limit << " | " << (e.contains("by") && e["by"].is_number() ? Fixed(e["by"].get<double>(), 3) : "") << " | "
      << Text(e.value("run", Json(""))) << " |\n";
  }
  return s.str();
}

}  // namespace cmx
