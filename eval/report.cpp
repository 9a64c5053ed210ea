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
#include "eval/report_rows.h"
#include "eval/sweep_decision.h"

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

// The detector's contact thresholds of the run (its parameters), "" when the run lacks them.
double ParamNumber(const ReportRow& r, const std::string& key) {
  const std::string v = r.param(key);
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  return (!v.empty() && *end == '\0') ? x : NAN;
}

void WriteRunPlots(const ReportRow& r, const std::string& dir, std::vector<std::string>& files) {
  const Json f = ReadJsonFile(r.frames_file);
  const std::string title = r.scene + " / " + r.noise + " / seed " + r.seed;
  std::vector<std::pair<double, double>> truth, detected;
  // Inclusive frame intervals [a, b] cover the frames' full width: a - 0.5 .. b + 0.5.
  for (const Json& iv : f.value("true_intervals", Json::array())) truth.emplace_back(iv[0].get<double>() - 0.5, iv[1].get<double>() + 0.5);
  for (const Json& iv : f.value("detected_intervals", Json::array())) detected.emplace_back(iv[0].get<double>() - 0.5, iv[1].get<double>() + 0.5);
  const std::vector<double> frames = Series(f.value("frames", Json::array()));
  std::pair<double, double> whole = {0, 0};  // the whole sequence, so the true interval is a band within it
  if (!frames.empty()) whole = {frames.front() - 0.5, frames.back() + 0.5};

  // Per-frame pose error of every interaction, over the whole sequence.
  PlotPanel rot{title + ": rotation error per frame", "frame", "rotation error [deg]", {}, truth, detected, {}, true, whole};
  PlotPanel tra{"translation error per frame", "frame", "translation error [mm]", {}, truth, detected, {}, true, whole};
  PlotPanel add{"ADD-S per frame", "frame", "ADD-S [mm]", {}, truth, detected, {}, true, whole};
  size_t k = 0;
  for (const Json& it : f.value("interactions", Json::array())) {
    const std::vector<double> x = Series(it.value("pose_frames", Json::array()));
    const std::string name = "int. " + std::to_string(k + 1) + " " + it.value("object", std::string());
    rot.series.push_back({name, x, Series(it.value("rotation_error_deg", Json::array())), Palette(k)});
    tra.series.push_back({name, x, Series(it.value("translation_error_mm", Json::array())), Palette(k)});
    add.series.push_back({name, x, Series(it.value("adds_mm", Json::array())), Palette(k)});
    ++k;
  }
  const std::string pose_png = dir + "/" + r.slug + "_pose.png";
  WriteColorPng(pose_png, RenderLinePlot({rot, tra, add}));
  files.push_back(pose_png);

  // Contact distance over time with the true interval shaded and the thresholds each curve is
  // held to: the detector's on the run's curve, the truth's on the true one.
  PlotPanel cd{title + ": actor-to-scene distance", "frame", "distance [mm]", {}, truth, detected, {}, true, whole};
  cd.series.push_back({"run", frames, Series(At(f, {"contact_distance_mm", "estimated"})), Palette(0)});
  cd.series.push_back({"true (mesh)", frames, Series(At(f, {"contact_distance_mm", "true"})), Palette(2)});
  const double enter = ParamNumber(r, "contact.enter_threshold"), exit = ParamNumber(r, "contact.exit_threshold");
  if (std::isfinite(enter)) cd.h_lines.push_back({1000 * enter, "enter " + Fixed(1000 * enter, 0) + " mm", Palette(0)});
  if (std::isfinite(exit) && exit != enter) cd.h_lines.push_back({1000 * exit, "exit " + Fixed(1000 * exit, 0) + " mm", {120, 160, 210}});
  if (At(f, {"contact_threshold_mm"}).is_number()) {
    const double t = At(f, {"contact_threshold_mm"}).get<double>();
    cd.h_lines.push_back({t, "truth " + Fixed(t, 0) + " mm", Palette(2)});
  }
  PlotPanel epe{"tracking end-point error per frame (mean)", "frame", "EPE [mm]", {}, truth, {}, {}, true, whole};
  size_t c = 0;
  for (const char* cls : {"all", "actor", "background", "object"})
    epe.series.push_back({cls, frames, Series(At(f, {"tracking_epe_mm", cls})), Palette(c++)});
  const std::string contact_png = dir + "/" + r.slug + "_contact.png";
  WriteColorPng(contact_png, RenderLinePlot({cd, epe}));
  files.push_back(contact_png);
}

// A value of the full tables: integers where the column counts and the value is whole.
std::string TableValue(const ReportColumn& c, double v, int decimals) {
  if (c.integer && std::isfinite(v) && v == std::round(v)) return Fixed(v, 0);
  return Fixed(v, decimals);
}

const char* Mark(bool ok) { return ok ? " ✓" : " ✗"; }

std::string Signed(double v, int decimals) {
  const std::string s = Fixed(v, decimals);
  return (std::isfinite(v) && v > 0 && s.find_first_not_of("0.") != std::string::npos) ? "+" + s : s;
}

// One line of the headline table (a run, or the mean of a group's runs).
struct HeadLine {
  std::vector<std::string> id;  // scene, noise, axes..., seed
  std::vector<const ReportRow*> runs;
  bool mean = false;
};

std::vector<std::string> HeadlineCells(const HeadLine& l) {
  auto mean = [&](const char* col) {
    std::vector<double> v;
    for (const ReportRow* r : l.runs) v.push_back(r->value(col));
    return MeanFinite(v);
  };
  std::vector<std::string> out;
  if (!l.mean) {
    const ReportRow& r = *l.runs.front();
    const TargetCheck& t = r.targets;
    const bool found = r.value("detected") == 1.0;
    out.push_back(t.all() ? "✓" : "✗");
    out.push_back(found ? Signed(r.value("onset_err_frames"), 0) + " / " + Signed(r.value("offset_err_frames"), 0) + Mark(t.timing)
                        : std::string("missed ✗"));
    out.push_back(Fixed(r.value("seg_iou"), 3) + (found ? Mark(t.iou) : ""));
    out.push_back(found ? Fixed(r.value("rot_med_deg"), 2) + Mark(t.rotation) : "");
    out.push_back(found ? Fixed(r.value("trans_med_mm"), 1) + Mark(t.translation) : "");
    out.push_back(Fixed(r.value("adds_mm"), 1));
    out.push_back(Fixed(r.value("false_interactions"), 0) + Mark(t.no_false));
  } else {
    int met = 0;
    for (const ReportRow* r : l.runs) met += r->targets.all() ? 1 : 0;
    out.push_back(std::to_string(met) + " of " + std::to_string(l.runs.size()));
    out.push_back(Signed(mean("onset_err_frames"), 1) + " / " + Signed(mean("offset_err_frames"), 1));
    out.push_back(Fixed(mean("seg_iou"), 3));
    out.push_back(Fixed(mean("rot_med_deg"), 2));
    out.push_back(Fixed(mean("trans_med_mm"), 1));
    out.push_back(Fixed(mean("adds_mm"), 1));
    out.push_back(Fixed(mean("false_interactions"), 1));
  }
  out.push_back(Fixed(mean("epe_all_med_mm"), 1));
  out.push_back(Fixed(mean("fps"), 1));
  return out;
}

std::string Joined(const std::set<std::string>& s) {
  std::string o;
  for (const std::string& x : s) o += (o.empty() ? "" : ", ") + x;
  return o;
}

}  // namespace

ReportResult WriteReport(const std::vector<std::string>& dirs, const ReportOptions& options) {
  options.Check();
  const auto& cols = ReportColumns();
  std::vector<ReportRow> rows = LoadReportRows(dirs);
  FillMissingParameters(rows, options.defaults);
  const std::vector<std::string> axes = SweepAxesOf(rows);
  std::sort(rows.begin(), rows.end(), [&](const ReportRow& a, const ReportRow& b) {
    if (a.scene != b.scene) return a.scene < b.scene;
    if (a.noise != b.noise) return a.noise < b.noise;
    for (const auto& k : axes)
      if (a.param(k) != b.param(k)) return LessNatural(a.param(k), b.param(k));
    if (a.seed != b.seed) return LessNatural(a.seed, b.seed);
    return a.run < b.run;
  });
  const int dec = options.decimals;

  // Groups (scene, noise, parameters): each run, then the group's mean when it has several.
  std::vector<HeadLine> lines;
  for (size_t i = 0; i < rows.size();) {
    size_t j = i;
    auto same_group = [&](const ReportRow& a, const ReportRow& b) {
      if (a.scene != b.scene || a.noise != b.noise) return false;
      for (const auto& k : axes)
        if (a.param(k) != b.param(k)) return false;
      return true;
    };
    while (j < rows.size() && same_group(rows[i], rows[j])) ++j;
    auto id = [&](const ReportRow& r, const std::string& seed) {
      std::vector<std::string> v = {r.scene, r.noise};
      for (const auto& a : axes) v.push_back(r.param(a));
      v.push_back(seed);
      return v;
    };
    HeadLine mean{id(rows[i], "mean (" + std::to_string(j - i) + ")"), {}, true};
    for (size_t k = i; k < j; ++k) {
      lines.push_back({id(rows[k], rows[k].seed), {&rows[k]}, false});
      mean.runs.push_back(&rows[k]);
    }
    if (j - i >= 2) lines.push_back(mean);
    i = j;
  }

  std::set<std::string> images, run_commits, scenes;
  int met = 0;
  for (const ReportRow& r : rows) {
    if (!r.image.empty()) images.insert(r.image);
    if (!r.run_commit.empty()) run_commits.insert(r.run_commit);
    scenes.insert(r.scene);
    met += r.targets.all() ? 1 : 0;
  }
  const std::string commit = CmxGitCommit();
  const std::string command = options.command.empty() ? "cmx report" : options.command;
  const std::string plots_dir = "plots";

  SweepDecision decision;
  if (!axes.empty())
    decision = DecideSweep(rows, axes, options.objective.empty() ? SweepObjective{} : ParseObjective(options.objective),
                           options.defaults, dec);

  // Markdown: what was run, the decision of a sweep, the headline table, where the rest is.
  std::ostringstream md;
  md << "# cmx results\n\n";
  md << "Command: `" << command << "`  \nReport: cmx `" << commit << "`; runs: " << rows.size() << ", made by cmx `"
     << (run_commits.empty() ? "?" : Joined(run_commits)) << "`";
  if (!images.empty()) md << "; images " << Joined(images);
  md << "  \nEvery metric of every run: [" << options.name << ".csv](" << options.name << ".csv), [" << options.name
     << ".json](" << options.name << ".json).\n\n";
  md << "**Targets met in " << met << " of " << rows.size() << " runs.** " << TargetsText() << "\n\n";
  if (!axes.empty()) md << SweepDecisionMarkdown(decision, dec) << "\n";
  md << "## Runs\n\n";
  md << "Per run: ✓ / ✗ = target met or not; onset / offset error in frames (positive = late), rotation and translation "
        "error medians over the interaction, ADD-S mean, EPE median over all points and frames. Bold: the mean of the "
        "runs above (seeds). Interaction values are means over a run's true interactions.\n\n|";
  // Runs that scene, noise, axes and seed do not tell apart (e.g. the same scene at other frame
  // rates) are told by their folder.
  std::set<std::vector<std::string>> seen;
  bool collide = false;
  for (const HeadLine& l : lines)
    if (!l.mean) collide |= !seen.insert(l.id).second;
  std::vector<std::string> heads = {"scene", "noise"};
  for (const auto& a : axes) heads.push_back(a.substr(a.find_last_of('.') + 1));
  heads.push_back("seed");
  if (collide) heads.push_back("run");
  for (const char* h : {"targets", "onset / offset [fr]", "seg IoU", "rot [deg]", "trans [mm]", "ADD-S [mm]", "false", "EPE [mm]", "fps"})
    heads.push_back(h);
  for (const auto& h : heads) md << " " << h << " |";
  md << "\n|";
  for (size_t i = 0; i < heads.size(); ++i) md << (i < 3 + axes.size() + (collide ? 1 : 0) ? "---|" : "---:|");
  md << "\n";
  for (const HeadLine& l : lines) {
    md << "|";
    for (const auto& s : l.id) md << " " << (l.mean && &s == &l.id.back() ? "**" + s + "**" : s) << " |";
    if (collide) md << " " << (l.mean ? "" : l.runs.front()->run) << " |";
    for (const auto& s : HeadlineCells(l)) md << " " << (l.mean && !s.empty() ? "**" + s + "**" : s) << " |";
    md << "\n";
  }

  // CSV: a header row of column names, then every run and group mean (provenance: the JSON).
  std::vector<std::string> id_names = {"scene", "noise"};
  for (const auto& a : axes) id_names.push_back(a);
  id_names.push_back("seed");
  id_names.push_back("run");
  std::ostringstream csv;
  for (size_t i = 0; i < id_names.size(); ++i) csv << (i ? "," : "") << CsvField(id_names[i]);
  for (const ReportColumn& c : cols) csv << "," << c.name;
  csv << "\n";
  Json jrows = Json::array();
  for (const HeadLine& l : lines) {
    std::vector<std::string> id = l.id;
    id.push_back(l.mean ? "" : l.runs.front()->run);
    std::vector<double> values;
    for (const ReportColumn& c : cols) {
      std::vector<double> v;
      for (const ReportRow* r : l.runs) v.push_back(r->value(c.name));
      values.push_back(MeanFinite(v));
    }
    for (size_t i = 0; i < id.size(); ++i) csv << (i ? "," : "") << CsvField(id[i]);
    for (size_t c = 0; c < cols.size(); ++c) csv << "," << TableValue(cols[c], values[c], dec);
    csv << "\n";
    Json jr = Json::object();
    for (size_t i = 0; i < id.size(); ++i) jr[id_names[i]] = id[i];
    for (size_t c = 0; c < cols.size(); ++c) jr[cols[c].name] = Rounded(values[c], dec);
    jr["is_mean"] = l.mean;
    jrows.push_back(jr);
  }

  // JSON: the same rows and numbers, with the provenance and the decision.
  Json table = Json::object();
  table["command"] = command;
  table["commit"] = commit;
  table["run_commits"] = run_commits;
  table["images"] = images;
  table["runs"] = static_cast<int>(rows.size());
  table["runs_meeting_targets"] = met;
  table["targets"] = TargetsText();
  table["sweep_axes"] = axes;
  Json colnames = Json::array();
  for (const auto& n : id_names) colnames.push_back(n);
  for (const ReportColumn& c : cols) colnames.push_back(c.name);
  table["columns"] = colnames;
  table["rows"] = jrows;
  if (!axes.empty()) table["decision"] = SweepDecisionJson(decision, dec);

  ReportResult out;
  out.runs = static_cast<int>(rows.size());
  fs::create_directories(options.out_dir);
  const std::string base = options.out_dir + "/" + options.name;

  if (options.plots) {
    const std::string pdir = options.out_dir + "/" + plots_dir;
    fs::create_directories(pdir);
    std::ostringstream links;
    for (const ReportRow& r : rows) {
      if (r.frames_file.empty() || !options.run_plots) continue;
      try {
        WriteRunPlots(r, pdir, out.plots);
        links << "- " << r.scene << " / " << r.noise << " / seed " << r.seed;
        for (const auto& a : axes) links << " / " << a.substr(a.find_last_of('.') + 1) << " " << r.param(a);
        links << ": [pose](" << plots_dir << "/" << r.slug << "_pose.png), [contact](" << plots_dir << "/" << r.slug << "_contact.png)\n";
      } catch (const std::exception& e) {
        LogWarning("report: no plots for " + r.run + ": " + e.what());
      }
    }
    // Heat maps of a sweep, one per objective column and scope: first axis across, second down.
    if (!axes.empty()) {
      const std::string ax = axes[0], ay = axes.size() > 1 ? axes[1] : "";
      auto short_key = [](const std::string& k) { return k.substr(k.find_last_of('.') + 1); };
      std::vector<std::string> xs, ys;
      for (const ReportRow& r : rows) {
        if (std::find(xs.begin(), xs.end(), r.param(ax)) == xs.end()) xs.push_back(r.param(ax));
        const std::string y = ay.empty() ? "" : r.param(ay);
        if (std::find(ys.begin(), ys.end(), y) == ys.end()) ys.push_back(y);
      }
      std::sort(xs.begin(), xs.end(), LessNatural);
      std::sort(ys.begin(), ys.end(), LessNatural);
      std::vector<std::string> scopes = {""};
      if (scenes.size() > 1) scopes.insert(scopes.end(), scenes.begin(), scenes.end());
      md << "\n## Heat maps\n\n";
      for (const std::string& metric : decision.objective.columns) {
        const ReportColumn& col = cols[static_cast<size_t>(ReportColumnIndex(metric))];
        md << "- " << col.header << ":";
        for (const std::string& scope : scopes) {
          HeatMap hm;
          hm.title = std::string(col.header) + (metric == "targets_met" ? " (fraction of runs)" : "") + ", mean over " +
                     (scope.empty() ? "all runs" : scope) + (axes.size() > 2 ? " (other axes averaged)" : "");
          hm.x_label = short_key(ax);
          hm.y_label = ay.empty() ? "" : short_key(ay);
          hm.x_ticks = xs;
          hm.y_ticks = ys;
          hm.higher_is_better = HigherIsBetter(metric);
          for (const std::string& y : ys) {
            std::vector<double> rowv;
            for (const std::string& x : xs) {
              std::vector<double> v;
              for (const ReportRow& r : rows)
                if ((scope.empty() || r.scene == scope) && r.param(ax) == x && (ay.empty() || r.param(ay) == y)) v.push_back(r.value(metric));
              rowv.push_back(MeanFinite(v));
            }
            hm.values.push_back(rowv);
          }
          const std::string name = "sweep_" + metric + (scope.empty() ? "" : "_" + scope) + ".png";
          WriteColorPng(pdir + "/" + name, RenderHeatMap(hm));
          out.plots.push_back(pdir + "/" + name);
          md << " [" << (scope.empty() ? "all runs" : scope) << "](" << plots_dir << "/" << name << ")";
        }
        md << "\n";
      }
    }
    if (!links.str().empty()) md << "\n## Plots per run\n\n" << links.str();
  }

  WriteTextFile(base + ".md", md.str());
  WriteTextFile(base + ".csv", csv.str());
  WriteJsonFile(base + ".json", table);
  out.files = {base + ".md", base + ".csv", base + ".json"};
  out.files.insert(out.files.end(), out.plots.begin(), out.plots.end());

  std::ostringstream summary;
  summary << rows.size() << " runs" << (images.empty() ? "" : " (" + Joined(images) + ")") << ": targets met in " << met << "\n";
  for (const HeadLine& l : lines)
    if (l.mean || (l.runs.size() == 1 && !std::any_of(lines.begin(), lines.end(), [&](const HeadLine& m) {
          return m.mean && std::find(m.runs.begin(), m.runs.end(), l.runs.front()) != m.runs.end();
        }))) {
      int k = 0;
      for (const ReportRow* r : l.runs) k += r->targets.all() ? 1 : 0;
      std::string id;
      for (size_t i = 0; i + 1 < l.id.size(); ++i) id += (id.empty() ? "" : " ") + l.id[i];
      summary << "  " << id << ": targets met in " << k << " of " << l.runs.size() << "\n";
    }
  if (!axes.empty()) summary << decision.sentence << "\n";
  summary << "wrote " << base << ".{md,csv,json}" << (out.plots.empty() ? "" : " and " + std::to_string(out.plots.size()) + " plots") << "\n";
  out.summary = summary.str();
  out.table = table;
  out.markdown = md.str();
  return out;
}

Json CheckRegression(const std::vector<std::string>& dirs, const Json& thresholds, const std::string& source) {
  if (!thresholds.is_object() || !thresholds.contains("checks") || !thresholds["checks"].is_array())
    throw std::runtime_error(source + ": expected {\"checks\": [{\"scene\", \"noise\", \"metric\", \"min\" | \"max\"}, ...]}");
  const std::vector<ReportRow> rows = LoadReportRows(dirs);
  const auto& cols = ReportColumns();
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
    for (const ReportRow& r : rows) {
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
  auto Text = [](const Json& v) { return v.is_string() ? v.get<std::string>() : v.is_null() ? std::string() : v.dump(); };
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
