// cmx sweep / cmx bench plumbing: grid parsing, cell planning, job lines, child processes, the
// bench summary; and a whole sweep driven through a fake cmx (a shell script standing in for
// synth/run/eval) so the best cell of the report is known (issue 6).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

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
  const std::string cell = "'my sweep/drawer_open/huber_delta-1e-4'";
  EXPECT_EQ(line,
            "mkdir -p " + cell + " && { test -e 'my sweep/drawer_open/huber_delta-1e-4/run/metrics.json' || { set -x; "
            "cmx synth scenes/drawer_open.json --out 'my sweep/drawer_open/huber_delta-1e-4/seq' --threads 2 && "
            "cmx run 'my sweep/drawer_open/huber_delta-1e-4/seq' --out 'my sweep/drawer_open/huber_delta-1e-4/run' --threads 2 "
            "--set nonrigid.huber_delta=1e-4 && "
            "cmx eval 'my sweep/drawer_open/huber_delta-1e-4/seq' 'my sweep/drawer_open/huber_delta-1e-4/run' && "
            "rm -rf 'my sweep/drawer_open/huber_delta-1e-4/seq'; } >> 'my sweep/drawer_open/huber_delta-1e-4/log.txt' 2>&1; }");
  // Keeping sequences, the cells share the scene's one SEQ, made under a lock by the first; with
  // force, a scored cell is redone.
  o.keep_sequences = true;
  o.force = true;
  const std::string shared = CellJobLine(cells[1], o);
  EXPECT_NE(shared.find("flock 'my sweep/drawer_open/seq.lock' sh -c 'test -e '\\''my sweep/drawer_open/seq/groundtruth/interactions.json'\\'' || cmx synth"),
            std::string::npos) << shared;
  EXPECT_EQ(shared.find("test -e 'my sweep/drawer_open/huber_delta-1e-4/run/metrics.json'"), std::string::npos) << shared;
  o.keep_sequences = false;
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
       mkdir -p "$out" && echo "{\"parameters\":{\"nonrigid\":{\"stiffness_weight\":$w}}}" > "$out/result.json"
       echo run >> "$seq/../run_calls" ;;
eval)  seq=$1; run=$2; w=$(sed 's/.*stiffness_weight":\([0-9]*\).*/\1/' "$run/result.json")
       [ "$w" = 400 ] && exit 1
       d=$(( w > 200 ? w - 200 : 200 - w ))
       cat > "$run/metrics.json" <<EOF
{"scene":"fake","noise":"none","seed":1,"interactions":[{"detected":true,"add_mm":{"mean":$d},"adds_mm":{"mean":$d}}],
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
  const Json& best = rep["decision"]["scopes"][0]["ranked"][0];
  EXPECT_EQ(best["cell"]["nonrigid.stiffness_weight"], "200") << rep.dump(2);
  EXPECT_NEAR(best["adds_mm"]["mean"].get<double>(), 0.0, 1e-12);
  EXPECT_TRUE(best["is_default"].get<bool>());  // cmx run's stiffness_weight is 200
  // A second sweep runs only the cell that failed; --force runs them all again.
  EXPECT_EQ(ReadTextFile(out + "/toy/run_calls"), "run\nrun\nrun\nrun\n");
  EXPECT_NE(std::system(cmd.c_str()), 0);
  EXPECT_NE(ReadTextFile(log).find("1 cells run, 3 already scored"), std::string::npos) << ReadTextFile(log);
  EXPECT_EQ(ReadTextFile(out + "/toy/run_calls"), "run\nrun\nrun\nrun\nrun\n");
  const std::string forced = cmd.substr(0, cmd.find(" > ")) + " --force > " + log + " 2>&1";
  EXPECT_NE(std::system(forced.c_str()), 0);
  EXPECT_NE(ReadTextFile(log).find("4 cells run, 0 already scored"), std::string::npos) << ReadTextFile(log);
  EXPECT_NE(ReadTextFile(out + "/toy/stiffness_weight-50/log.txt").find("$ " + fake + " run"), std::string::npos);
  // --emit-jobs writes the lines and runs nothing; given relative paths, the lines hold absolute
  // ones and run from any folder; the two cells share one synthesized sequence.
  const std::string jobs_cmd = "cd " + d + " && " + std::string(CMX_BINARY) + " sweep --cmx " + fake +
                               " --grid nonrigid.stiffness_weight=1,2 toy.json --out jobs_out --emit-jobs jobs.txt > " + log + " 2>&1";
  EXPECT_EQ(std::system(jobs_cmd.c_str()), 0) << ReadTextFile(log);
  EXPECT_FALSE(fs::exists(d + "/jobs_out/toy/stiffness_weight-1/run"));
  const std::string jobs = ReadTextFile(d + "/jobs.txt");
  EXPECT_EQ(std::count(jobs.begin(), jobs.end(), '\n'), 2);
  EXPECT_NE(jobs.find(d + "/jobs_out/toy/"), std::string::npos) << jobs;
  EXPECT_NE(jobs.find(d + "/toy.json"), std::string::npos) << jobs;
  const std::string elsewhere = TempDir("elsewhere");
  std::stringstream lines(jobs);
  for (std::string line; std::getline(lines, line);)
    EXPECT_EQ(std::system(("cd " + elsewhere + " && /bin/sh -c " + ShellQuote(line)).c_str()), 0) << line;
  EXPECT_TRUE(fs::exists(d + "/jobs_out/toy/stiffness_weight-1/run/metrics.json"));
  EXPECT_TRUE(fs::exists(d + "/jobs_out/toy/stiffness_weight-2/run/metrics.json"));
  EXPECT_TRUE(fs::is_empty(elsewhere));
  EXPECT_EQ(ReadTextFile(d + "/jobs_out/toy/synth_calls"), "synth\n");
  EXPECT_NE(ReadTextFile(d + "/jobs_out/toy/stiffness_weight-2/log.txt").find(fake + " run"), std::string::npos)
      << ReadTextFile(d + "/jobs_out/toy/stiffness_weight-2/log.txt");
  // A finished job line does nothing when run again.
  EXPECT_EQ(std::system(("/bin/sh -c " + ShellQuote(jobs.substr(0, jobs.find('\n')))).c_str()), 0);
  EXPECT_EQ(ReadTextFile(d + "/jobs_out/toy/run_calls"), "run\nrun\n");
  fs::remove_all(elsewhere);
  fs::remove_all(d);
}

// The real cmx on a tiny scene (the drawer at 160x120): a 2 x 2 stiffness x Huber sweep whose
// report names one best cell and its margin and marks the default; a second sweep runs no cell.
TEST(EvalSweep, ARealTwoByTwoSweepDecidesAndRerunsNothing) {
  const std::string d = TempDir("real");
  const std::string cmd = std::string(CMX_BINARY) + " sweep --grid nonrigid.stiffness_weight=100,200 --grid nonrigid.huber_delta=1e-4,1e-3 " +
                          CMX_SOURCE_DIR + "/scenes/drawer_open.json --synth-set scene.image_scale=0.25 --out " + d + "/sw > " + d +
                          "/log.txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadTextFile(d + "/log.txt");
  EXPECT_NE(ReadTextFile(d + "/log.txt").find("4 cells run, 0 already scored"), std::string::npos) << ReadTextFile(d + "/log.txt");
  const Json rep = ReadJsonFile(d + "/sw/report/report.json");
  const Json& all = rep["decision"]["scopes"][0];
  ASSERT_EQ(all["ranked"].size(), 4u);
  EXPECT_EQ(all["tied"], 1) << rep["decision"].dump(2);
  EXPECT_EQ(all["default_rank"].is_number(), true);  // stiffness 200, delta 1e-4 is a cell
  const std::string sentence = rep["decision"]["sentence"];
  EXPECT_NE(sentence.find(" is best over all 4 runs ("), std::string::npos) << sentence;
  EXPECT_NE(sentence.find("; the runner-up, "), std::string::npos) << sentence;
  EXPECT_NE(sentence.find(" against "), std::string::npos) << sentence;  // the margin
  const std::string md = ReadTextFile(d + "/sw/report/report.md");
  EXPECT_NE(md.find(sentence), std::string::npos);
  EXPECT_NE(md.find("**default**"), std::string::npos);
  const auto mtime = fs::last_write_time(d + "/sw/drawer_open/stiffness_weight-100_huber_delta-1e-4/run/metrics.json");
  ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadTextFile(d + "/log.txt");
  EXPECT_NE(ReadTextFile(d + "/log.txt").find("0 cells run, 4 already scored"), std::string::npos) << ReadTextFile(d + "/log.txt");
  EXPECT_EQ(fs::last_write_time(d + "/sw/drawer_open/stiffness_weight-100_huber_delta-1e-4/run/metrics.json"), mtime);
  fs::remove_all(d);
}

}  // namespace
}  // namespace cmx
