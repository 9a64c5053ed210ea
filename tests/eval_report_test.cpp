// cmx report: merging metrics.json files into tables with the same numbers, means across seeds,
// the targets each run meets, a sweep's decision (best cell, margins, ties, the default), plots;
// an empty folder is a clear error.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "core/fs.h"
#include "core/image_io.h"
#include "eval/plot.h"
#include "eval/report.h"
#include "eval/report_rows.h"
#include "eval/sweep_decision.h"

namespace cmx {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const std::string d = (fs::temp_directory_path() / ("cmx_report_test_" + std::to_string(::getpid()) + "_" + name)).string();
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Json Metrics(const std::string& scene, int seed, double add, double iou, double w_stiff) {
  auto stats = [](double v) { return Json{{"mean", v}, {"median", v}, {"max", v}}; };
  Json it = {{"detected", true}, {"onset_error_frames", 1}, {"offset_error_frames", -2}, {"onset_error_ms", 33.3},
             {"contact_point_error_mm", stats(4.0)}, {"segmentation_iou", iou},
             {"rotation_error_deg", {{"mean", 1.5}, {"median", 1.2}, {"max", 2.0}}},
             {"translation_error_mm", {{"mean", 3.0}, {"median", 2.5}, {"max", 4.0}}}, {"add_mm", stats(add)}, {"adds_mm", stats(add)}, {"bop_recall", 1.0}};
  auto epe = [](double v) { return Json{{"mean", v}, {"median", v}, {"p90", v}}; };
  return {{"scene", scene}, {"frames", 60}, {"threads", 2}, {"noise", "none"}, {"seed", seed},
          {"interactions", {it}}, {"false_interactions", 0}, {"actor_iou", 0.9},
          {"tracking_epe_mm", {{"all", epe(2)}, {"actor", epe(3)}, {"background", epe(1)}, {"object", epe(2.5)}}},
          {"runtime_s", {{"total", 10.0}, {"tracking", 8.0}}}, {"fps", 6.0}, {"peak_rss_mb", 500.0},
          {"parameters", {{"nonrigid", {{"stiffness_weight", w_stiff}, {"seed", seed}}}}}};
}

void WriteMetrics(const std::string& path, const Json& m) {
  fs::create_directories(fs::path(path).parent_path());
  WriteJsonFile(path, m);
}

TEST(EvalReport, EmptyFolderIsAClearError) {
  const std::string d = TempDir("empty");
  try {
    ReportOptions o;
    o.out_dir = d + "/out";
    WriteReport({d}, o);
    ADD_FAILURE() << "no error for an empty folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no metrics.json under " + d), std::string::npos) << e.what();
  }
  EXPECT_THROW(WriteReport({d + "/does_not_exist"}), std::runtime_error);
  fs::remove_all(d);
}

TEST(EvalReport, MeansAcrossSeedsAreTheSameInAllTables) {
  const std::string d = TempDir("seeds");
  WriteMetrics(d + "/a/s1/metrics.json", Metrics("drawer", 1, 10.0, 0.8, 200));
  WriteMetrics(d + "/a/s2/metrics.json", Metrics("drawer", 2, 20.0, 0.6, 200));
  WriteMetrics(d + "/b/metrics.json", Metrics("door", 1, 7.0, 0.5, 200));
  ReportOptions o;
  o.out_dir = d + "/out";
  o.command = "cmx report test";
  const ReportResult r = WriteReport({d + "/a", d + "/b"}, o);
  EXPECT_EQ(r.runs, 3);
  const Json t = ReadJsonFile(d + "/out/report.json");
  EXPECT_EQ(t["command"], "cmx report test");
  EXPECT_TRUE(t["sweep_axes"].empty());  // same stiffness everywhere; seeds are never axes
  // Rows: door s1 (one seed: no mean row), drawer s1, drawer s2, drawer mean.
  ASSERT_EQ(t["rows"].size(), 4u);
  EXPECT_FALSE(t["rows"][0]["is_mean"].get<bool>());
  const Json& mean = t["rows"][3];
  EXPECT_TRUE(mean["is_mean"].get<bool>());
  EXPECT_EQ(mean["scene"], "drawer");
  EXPECT_NEAR(mean["add_mm"].get<double>(), 15.0, 1e-9);
  EXPECT_NEAR(mean["seg_iou"].get<double>(), 0.7, 1e-9);
  const std::string md = ReadTextFile(d + "/out/report.md");
  EXPECT_NE(md.find("cmx report test"), std::string::npos);
  EXPECT_NE(md.find("**15.0**"), std::string::npos) << md;  // the mean ADD-S in the headline table
  EXPECT_NE(md.find("| drawer | none | 1 | ✗ | +1 / -2 ✗ | 0.800 ✗ | 1.20 ✗ | 2.5 ✓ | 10.0 | 0 ✓ |"), std::string::npos) << md;
  EXPECT_NE(md.find("**Targets met in 0 of 3 runs.**"), std::string::npos) << md;
  const std::string csv = ReadTextFile(d + "/out/report.csv");
  EXPECT_EQ(csv.rfind("scene,noise,seed,run,targets_met,detected,", 0), 0u) << csv;  // the header row comes first
  // Counts as integers; then rot / trans means, their medians, ADD, ADD-S.
  EXPECT_NE(csv.find("drawer,none,mean (2),,0,1,1,-2,33.300,4.000,0.700,1.500,3.000,1.200,2.500,15.000,15.000"), std::string::npos) << csv;
  EXPECT_NE(csv.find("drawer,none,1,a/s1,0,1,1,-2,"), std::string::npos) << csv;  // runs named below the folders they share
  fs::remove_all(d);
}

TEST(EvalReport, SweepAxesAndTheDecision) {
  const std::string d = TempDir("sweep");
  int i = 0;
  for (double w : {100.0, 200.0, 400.0})
    for (int seed : {1, 2}) WriteMetrics(d + "/c" + std::to_string(i++) + "/metrics.json", Metrics("drawer", seed, w == 200 ? 5.0 : 9.0 + seed, 0.7, w));
  ReportOptions o;
  o.out_dir = d + "/out";
  o.defaults = {{"nonrigid", {{"stiffness_weight", 400.0}}}};
  const ReportResult r = WriteReport({d}, o);
  const Json t = ReadJsonFile(d + "/out/report.json");
  ASSERT_EQ(t["sweep_axes"].size(), 1u);
  EXPECT_EQ(t["sweep_axes"][0], "nonrigid.stiffness_weight");
  const Json& all = t["decision"]["scopes"][0];
  EXPECT_EQ(all["tied"], 1);
  EXPECT_EQ(all["ranked"][0]["cell"]["nonrigid.stiffness_weight"], "200.0");
  EXPECT_EQ(all["ranked"][0]["runs"], 2);
  EXPECT_NEAR(all["ranked"][0]["adds_mm"]["mean"].get<double>(), 5.0, 1e-9);
  EXPECT_NEAR(all["ranked"][1]["adds_mm"]["lowest"].get<double>(), 10.0, 1e-9);  // the seed spread
  EXPECT_NEAR(all["ranked"][1]["adds_mm"]["highest"].get<double>(), 11.0, 1e-9);
  EXPECT_EQ(all["default_rank"], 2);  // 400 ties 100 on ADD-S and IoU: both rank 2
  EXPECT_EQ(all["ranked"][2]["rank"], 2);
  const std::string sentence = t["decision"]["sentence"];
  EXPECT_NE(sentence.find("stiffness_weight 200.0 is best over all 6 runs"), std::string::npos) << sentence;
  EXPECT_NE(sentence.find("ADD-S [mm] 5.000 against 10.500 (5.500 better)"), std::string::npos) << sentence;
  EXPECT_NE(sentence.find("The default (stiffness_weight 400.0) ranks 2 of 3 (tied)"), std::string::npos) << sentence;
  const std::string md = ReadTextFile(d + "/out/report.md");
  EXPECT_NE(md.find(sentence), std::string::npos);
  EXPECT_NE(md.find("| 2 (tie) | 400.0 **default** |"), std::string::npos) << md;
  EXPECT_NE(md.find("10.500 (10.000–11.000)"), std::string::npos) << md;
  EXPECT_NE(md.find("](plots/sweep_adds_mm.png)"), std::string::npos) << md;
  EXPECT_TRUE(PathExists(d + "/out/plots/sweep_adds_mm.png"));
  EXPECT_NE(r.summary.find(sentence), std::string::npos) << r.summary;
  fs::remove_all(d);
}

TEST(EvalReport, EqualCellsAreReportedAsATie) {
  const std::string d = TempDir("tie");
  for (double w : {100.0, 200.0, 400.0}) WriteMetrics(d + "/w" + Fixed(w, 0) + "/metrics.json", Metrics("drawer", 1, w == 400 ? 8.0 : 5.0, 0.7, w));
  const std::vector<ReportRow> rows = LoadReportRows({d});
  const SweepDecision dec = DecideSweep(rows, SweepAxesOf(rows), SweepObjective{}, Json::object(), 3);
  ASSERT_EQ(dec.scopes.size(), 1u);
  EXPECT_EQ(dec.scopes[0].tied, 2);
  EXPECT_EQ(dec.scopes[0].default_rank, -1);
  EXPECT_NE(dec.sentence.find("2 cells tie for best over all 3 runs (stiffness_weight 100.0; stiffness_weight 200.0)"), std::string::npos)
      << dec.sentence;
  EXPECT_NE(dec.sentence.find("not a cell of this sweep"), std::string::npos) << dec.sentence;
  EXPECT_NE(SweepDecisionMarkdown(dec, 3).find("| 1 (tie) | 200.0 |"), std::string::npos);
  // Another objective decides otherwise: the higher IoU is the same everywhere, ADD breaks nothing.
  EXPECT_EQ(ParseObjective("seg_iou,add_mm").columns.size(), 2u);
  EXPECT_THROW(ParseObjective("seg_iou,nope"), std::invalid_argument);
  fs::remove_all(d);
}

// The CSV is read by standard readers: its first line names the columns.
TEST(EvalReport, CsvHeaderIsReadByPythonsCsvModule) {
  const std::string d = TempDir("csv");
  WriteMetrics(d + "/r/metrics.json", Metrics("drawer", 1, 5.0, 0.97, 200));
  ReportOptions o;
  o.out_dir = d + "/out";
  o.plots = false;
  WriteReport({d}, o);
  const std::string py =
      "import csv, sys\n"
      "rows = list(csv.DictReader(open(sys.argv[1])))\n"
      "assert rows and rows[0]['scene'] == 'drawer' and float(rows[0]['seg_iou']) == 0.97, rows\n"
      "assert rows[0]['targets_met'] in ('0', '1') and rows[0]['detected'] == '1', rows\n";
  WriteTextFile(d + "/check.py", py);
  EXPECT_EQ(std::system(("python3 " + d + "/check.py " + d + "/out/report.csv").c_str()), 0);
  fs::remove_all(d);
}

TEST(EvalReport, RegressionCheckSaysWhatRegressedAndByHowMuch) {
  const std::string d = TempDir("regress");
  WriteMetrics(d + "/r1/metrics.json", Metrics("drawer", 1, 12.0, 0.8, 200));
  WriteMetrics(d + "/r2/metrics.json", Metrics("door", 1, 7.0, 0.5, 200));
  const Json thresholds = {{"checks",
                            {{{"scene", "*"}, {"noise", "*"}, {"metric", "add_mm"}, {"max", 10.0}},
                             {{"scene", "drawer"}, {"noise", "none"}, {"metric", "seg_iou"}, {"min", 0.75}},
                             {{"scene", "pitcher"}, {"metric", "seg_iou"}, {"min", 0.5}}}}};
  const Json r = CheckRegression({d}, thresholds);
  EXPECT_FALSE(r["passed"].get<bool>());
  EXPECT_EQ(r["failed"], 2);  // drawer ADD 12 > 10 (by 2), and no pitcher run at all
  bool saw = false;
  for (const Json& e : r["results"])
    if (!e["passed"].get<bool>() && e["metric"] == "add_mm") {
      saw = true;
      EXPECT_EQ(e["scene"], "drawer");
      EXPECT_NEAR(e["by"].get<double>(), 2.0, 1e-12);
    }
  EXPECT_TRUE(saw);
  const std::string table = FormatRegression(r);
  EXPECT_NE(table.find("2 of 4 checks FAILED"), std::string::npos) << table;
  EXPECT_NE(table.find("| add_mm | drawer | none | 1 | 12.000 | <= 10.000 | 2.000 |"), std::string::npos) << table;
  const Json ok = CheckRegression({d}, {{"checks", {{{"metric", "add_mm"}, {"max", 20.0}}}}});
  EXPECT_TRUE(ok["passed"].get<bool>());
  EXPECT_THROW(CheckRegression({d}, {{"checks", {{{"metric", "nope"}, {"max", 1.0}}}}}), std::runtime_error);
  EXPECT_THROW(CheckRegression({d}, {{"checks", {{{"metric", "add_mm"}, {"max", 1.0}, {"min", 0.0}}}}}), std::runtime_error);
  fs::remove_all(d);
}

TEST(EvalReport, PlotsDrawTheirSeries) {
  PlotPanel p;
  p.title = "test";
  p.series.push_back({"s", {0, 1, 2, 3}, {0, 1, 4, 9}, {255, 0, 0}});
  p.shaded_x = {{1, 2}};
  const ColorImage img = RenderLinePlot({p, p}, 400, 200);
  ASSERT_EQ(img.width, 400);
  ASSERT_EQ(img.height, 400);
  int red = 0, grey = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      const uint8_t* c = img.at(u, v);
      red += (c[0] > 200 && c[1] < 60 && c[2] < 60);
      grey += (c[0] == 225 && c[1] == 225 && c[2] == 225);
    }
  EXPECT_GT(red, 200);   // the curve
  EXPECT_GT(grey, 1000); // the shaded interval
  HeatMap h;
  h.values = {{1, 2}, {3, NAN}};
  h.x_ticks = {"a", "b"};
  h.y_ticks = {"c", "d"};
  const ColorImage hm = RenderHeatMap(h, 100, 50);
  EXPECT_EQ(hm.width, 40 + 200 + 110);  // tick labels, cells, colour bar
  EXPECT_EQ(hm.height, 50 + 50 + 100);
}

}  // namespace
}  // namespace cmx
