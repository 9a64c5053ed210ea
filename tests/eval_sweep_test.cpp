// cmx sweep / cmx bench plumbing: grid parsing, cell planning, job lines, child processes, the
// bench summary; and a whole sweep driven through a fake cmx (a shell script standing in for
// synth/run/eval) so the best cell of the report is known (issue 6).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/fs.h"
#include "eval/sweep.h"

namespace cmx {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const std::string d = (fs::temp_directory_path() / ("cmx_sweep_test_" + std::to_string(::getpid()) + "_" + name)).string();
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

bool Contains(const std::vector<std::string>& v, const std::string& a, const std::string& b) {
  for (size_t i = 0; i + 1 < v.size(); ++i)
    if (v[i] == a && v[i + 1] == b) return true;
  return false;
}

TEST(EvalSweep, GridArguments) {
  const SweepAxis a = ParseGridArgument("nonrigid.huber_delta=1e-5,1e-4,1e-3");
  EXPECT_EQ(a.key, "nonrigid.huber_delta");
  ASSERT_EQ(a.values.size(), 3u);
  EXPECT_EQ(a.values[1], "1e-4");
  for (const char* bad : {"nonrigid.w", "=1,2", "stiffness=1,2", "nonrigid.w=", "nonrigid.w=1,,2", "nonrigid.w=1,", "nonrigid.w=1,1"})
    EXPECT_THROW(ParseGridArgument(bad), std::invalid_argument) << bad;
}

TEST(EvalSweep, PlanCoversTheGridFirstAxisSlowest) {
  SweepOptions o;
  o.out_dir = "out";
  o.cmx = "/bin/cmx";
  o.threads = 3;
  o.synth_sets = {"scene.image_scale=0.25"};
  const auto cells = PlanSweep({"scenes/drawer_open.json", "scenes/door_open.json"},
                               {ParseGridArgument("nonrigid.stiffness_weight=50,100,200,400"), ParseGridArgument("scene.seed=1,2,3")}, o);
  ASSERT_EQ(cells.size(), 2u * 4 * 3);
  EXPECT_EQ(cells[0].name, "stiffness_weight-50_seed-1");
  EXPECT_EQ(cells[1].name, "stiffness_weight-50_seed-2");
  EXPECT_EQ(cells[3].name, "stiffness_weight-100_seed-1");
  EXPECT_EQ(cells[12].scene, "door_open");
  const SweepCell& c = cells[5];  // drawer, w = 100, seed 3
  EXPECT_EQ(c.dir, "out/drawer_open/stiffness_weight-100_seed-3");
  EXPECT_TRUE(Contains(c.run_cmd, "--set", "nonrigid.stiffness_weight=100"));
  EXPECT_FALSE(Contains(c.run_cmd, "--set", "scene.seed=3"));
  EXPECT_TRUE(Contains(c.synth_cmd, "--set", "scene.seed=3"));
  EXPECT_TRUE(Contains(c.synth_cmd, "--set", "scene.image_scale=0.25"));
  EXPECT_TRUE(Contains(c.run_cmd, "--threads", "3"));
  EXPECT_TRUE(Contains(c.run_cmd, "--out", c.run_dir));
  EXPECT_EQ(c.eval_cmd, (std::vector<std::string>{"/bin/cmx", "eval", c.seq_dir, c.run_dir}));
  // Cells differing only in run parameters share a sequence; another seed is another sequence.
  EXPECT_EQ(cells[2].seq_dir, cells[5].seq_dir);
  EXPECT_NE(cells[0].seq_dir, cells[1].seq_dir);
  EXPECT_THROW(PlanSweep({}, {}, o), std::invalid_argument);
  EXPECT_THROW(PlanSweep({"a.json"}, {ParseGridArgument("a.b=1"), ParseGridArgument("a.b=2")}, o), std::invalid_argument);
  EXPECT_THROW(PlanSweep({"x/a.json", "y/a.json"}, {}, o), std::invalid_argument);  // same folder twice
}

TEST(EvalSweep, JobLinesAreSelfContainedAndQuoted) {
  EXPECT_EQ(ShellQuote("nonrigid.w=1e-4"), "nonrigid.w=1e-4");
  EXPECT_EQ(ShellQuote("a b"), "'a b'");
  EXPECT_EQ(ShellQuote("it's"), "'it'\\''s'");
  SweepOptions o;
  o.out_dir = "my sweep";
  o.cmx = "cmx";
  o.keep_sequences = false;
  const auto cells = PlanSweep({"scenes/drawer_open.json"}, {ParseGridArgument("nonrigid.huber_delta=1e-5,1e-4")}, o);
  const std::string line = CellJobLine(cells[1], o);
  EXPECT_EQ(line,
            "mkdir -p 'my sweep/drawer_open/huber_delta-1e-4' && "
            "cmx synth scenes/drawer_open.json --out 'my sweep/drawer_open/huber_delta-1e-4/seq' --threads 2 && "
            "cmx run 'my sweep/drawer_open/huber_delta-1e-4/seq' --out 'my sweep/drawer_open/huber_delta-1e-4/run' --threads 2 "
            "--set nonrigid.huber_delta=1e-4 && "
            "cmx eval 'my sweep/drawer_open/huber_delta-1e-4/seq' 'my sweep/drawer_open/huber_delta-1e-4/run' && "
            "rm -rf 'my sweep/drawer_open/huber_delta-1e-4/seq'");
  const std::string d = TempDir("jobs");
  EXPECT_EQ(WriteJobsFile(d + "/jobs.txt", cells, o), 2);
  const std::string text = ReadTextFile(d + "/jobs.txt");
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 2);
  fs::remove_all(d);
}

TEST(EvalSweep, ChildProcessStatusAndLog) {
  const std::string d = TempDir("proc");
  EXPECT_EQ(RunProcess({"/bin/sh", "-c", "echo hello; echo oops >&2; exit 3"}, d + "/log.txt"), 3);
  const std::string log = ReadTextFile(d + "/log.txt");
  EXPECT_NE(log.find("hello"), std::string::npos);
  EXPECT_NE(log.find("oops"), std::string::npos);
  EXPECT_EQ(RunProcess({"/nonexistent/cmx"}, d + "/log.txt"), 127);
  fs::remove_all(d);
}

TEST(EvalSweep, BenchSummaryTakesMedians) {
  const std::string d = TempDir("bench");
  std::vector<std::string> dirs;
  const double tracking[] = {3.0, 9.0, 4.0};
  for (int r = 0; r < 3; ++r) {
    const std::string run = d + "/run_" + std::to_string(r);
    fs::create_directories(run);
    WriteJsonFile(run + "/result.json", {{"sequence", {{"frames", 60}}},
                                         {"stage_seconds", {{"tracking", tracking[r]}, {"contact", 1.0}}},
                                         {"peak_rss_mb", 100.0 + r}});
    dirs.push_back(run);
  }
  const Json j = SummarizeBenchRuns({{"drawer_open", dirs}}, 2);
  ASSERT_EQ(j["benchmarks"].size(), 1u);
  const Json& b = j["benchmarks"][0];
  EXPECT_EQ(b["name"], "e2e/drawer_open/threads:2_median");
  EXPECT_EQ(b["repetitions"], 3);
  EXPECT_NEAR(b["real_time"].get<double>(), 5.0, 1e-12);  // totals 4, 10, 5
  EXPECT_NEAR(b["stage_tracking_s"].get<double>(), 4.0, 1e-12);
  EXPECT_NEAR(b["fps"].get<double>(), 12.0, 1e-12);       // fps 15, 6, 12
  EXPECT_NEAR(b["peak_rss_mb"].get<double>(), 101.0, 1e-12);
  EXPECT_TRUE(j["context"].contains("num_cpus"));
  EXPECT_EQ(j["context"]["threads"], 2);
  fs::remove_all(d);
}

// A stand-in for cmx: "synth" makes a folder with groundtruth/interactions.json; "run" records
// its --set in result.json; "eval" writes a metrics.json whose ADD is |w - 200| + seed, so the
// best stiffness is 200 whatever the seed.
const char* kFakeCmx = R"(#!/bin/sh
cmd=$1; shift
case $cmd in
synth) out=""; while [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2; shift; done
       mkdir -p "$out/groundtruth" && echo '{}' > "$out/groundtruth/interactions.json"; echo synth >> "$out/../synth_calls" ;;
run)   seq=$1; out=""; w=0; while [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2
         case $2 in nonrigid.stiffness_weight=*) w=${2#*=} ;; esac; shift; done
       mkdir -p "$out" && echo "{\"parameters\":{\"nonrigid\":{\"stiffness_weight\":$w}}}" > "$out/result.json" ;;
eval)  seq=$1; run=$2; w=$(sed 's/.*stiffness_weight":\([0-9]*\).*/\1/' "$run/result.json")
       [ "$w" = 400 ] && exit 1
       d=$(( w > 200 ? w - 200 : 200 - w ))
       cat > "$run/metrics.json" <<EOF
{"scene":"fake","noise":"none","seed":1,"interactions":[{"detected":true,"add_mm":{"mean":$d}}],
 "tracking_epe_mm":{},"parameters":{"nonrigid":{"stiffness_weight":$w}}}
EOF
       ;;
esac
)";

TEST(EvalSweep, WholeSweepThroughAFakeCmx) {
  const std::string d = TempDir("whole");
  const std::string fake = d + "/fake_cmx.sh";
  {
    std::ofstream f(fake);
    f << kFakeCmx;
  }
  ::chmod(fake.c_str(), 0755);
  {
    std::ofstream s(d + "/toy.json");
    s << "{}";
  }
  const std::string out = d + "/sweep";
  const std::string log = d + "/log.txt";
  const std::string cmd = std::string(CMX_BINARY) + " sweep --cmx " + fake + " --grid nonrigid.stiffness_weight=50,100,200,400 " + d +
                          "/toy.json --out " + out + " > " + log + " 2>&1";
  // The w = 400 cell fails in eval: the sweep reports the others and exits non-zero.
  EXPECT_NE(std::system(cmd.c_str()), 0) << ReadTextFile(log);
  EXPECT_NE(ReadTextFile(log).find("1 of 4 cells failed"), std::string::npos) << ReadTextFile(log);
  // One synthesis for the four cells (they differ only in run parameters).
  EXPECT_EQ(ReadTextFile(out + "/toy/synth_calls"), "synth\n");
  const Json rep = ReadJsonFile(out + "/report/report.json");
  EXPECT_EQ(rep["runs"], 3);
  bool found = false;
  for (const Json& b : rep["best_cells"])
    if (b["metric"] == "add_mm") {
      found = true;
      EXPECT_EQ(b["cell"]["nonrigid.stiffness_weight"], "200");
      EXPECT_NEAR(b["value"].get<double>(), 0.0, 1e-12);
    }
  EXPECT_TRUE(found) << rep.dump(2);
  // --emit-jobs writes the lines and runs nothing.
  const std::string jobs_cmd = std::string(CMX_BINARY) + " sweep --cmx " + fake + " --grid nonrigid.stiffness_weight=1,2 " + d +
                               "/toy.json --out " + d + "/jobs_out --emit-jobs " + d + "/jobs.txt > " + log + " 2>&1";
  EXPECT_EQ(std::system(jobs_cmd.c_str()), 0) << ReadTextFile(log);
  EXPECT_FALSE(fs::exists(d + "/jobs_out/toy/stiffness_weight-1/run"));
  const std::string jobs = ReadTextFile(d + "/jobs.txt");
  EXPECT_EQ(std::count(jobs.begin(), jobs.end(), '\n'), 2);
  // A job line runs unchanged in a shell.
  const std::string first = jobs.substr(0, jobs.find('\n'));
  EXPECT_EQ(std::system(("/bin/sh -c " + ShellQuote(first)).c_str()), 0);
  EXPECT_TRUE(fs::exists(d + "/jobs_out/toy/stiffness_weight-1/run/metrics.json"));
  fs::remove_all(d);
}

}  // namespace
}  // namespace cmx
