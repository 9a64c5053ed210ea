// Output folders (core/output_dir.h): what may never be replaced, the lock, the swap, and what
// a kill or an interrupt at each step of the swap leaves behind (the last through
// output_fault_helper, the module built with its fault points).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "core/output_dir.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

void Put(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}
std::string Get(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Asserts that constructing the output throws a message holding `fragment`.
void ExpectRefused(const std::string& out, const OutputSpec& spec, const std::string& fragment) {
  try {
    StagedOutputDir d(out, spec);
    ADD_FAILURE() << out << " was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

// Names in `dir` other than the given ones (leftover staging folders, locks).
std::vector<std::string> Leftovers(const std::string& dir, const std::vector<std::string>& expected) {
  std::vector<std::string> extra;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (std::find(expected.begin(), expected.end(), n) == expected.end()) extra.push_back(n);
  }
  return extra;
}

TEST(OutputDir, NeverTheInputNorAroundItNorInsideIt) {
  TempDir t;
  const std::string seq = t / "d/seq";
  Put(seq + "/rgb.txt", "frames");
  const OutputSpec spec{"run", {seq}, {}, true};  // even with force
  ExpectRefused(seq, spec, "is the input");
  ExpectRefused(seq + "/", spec, "is the input");
  ExpectRefused(t / "d", spec, "contains the input");
  ExpectRefused(t / "d/seq/run", spec, "lies inside the input");
  ExpectRefused(t / "d/../d/seq", spec, "is the input");
  EXPECT_EQ(Get(seq + "/rgb.txt"), "frames");
  EXPECT_EQ(Leftovers(t / "d", {"seq"}), std::vector<std::string>{});
  // A host input may hold the output (cmx render's RUN/figures), not be it.
  StagedOutputDir inside(t / "d/seq/figures", {"figures", {seq}, {seq}, false});
  ExpectRefused(seq, {"figures", {seq}, {seq}, false}, "is the input");
}

TEST(OutputDir, NeverTheCurrentFolderOrAnAncestor) {
  TempDir t;
  Put(t / "w/keep.txt", "mine");
  const fs::path before = fs::current_path();
  fs::current_path(t / "w");
  const OutputSpec spec{"run", {}, {}, true};
  ExpectRefused(".", spec, "current folder");
  ExpectRefused("./", spec, "current folder");
  ExpectRefused("..", spec, "current folder");
  ExpectRefused("/", spec, "current folder");
  fs::current_path(before);
  EXPECT_EQ(Get(t / "w/keep.txt"), "mine");
}

TEST(OutputDir, ExistingTargetsThatAreNotOutputsOfThisKindAreKept) {
  TempDir t;
  Put(t / "file", "a file");
  ExpectRefused(t / "file", {"run", {}, {}, true}, "not a folder");
  EXPECT_EQ(Get(t / "file"), "a file");
  ExpectRefused(t / "file/run", {"run", {}, {}, false}, "cannot create its parent folder");
  ExpectRefused("", {"run", {}, {}, false}, "empty");

  Put(t / "foreign/notes.txt", "notes");
  ExpectRefused(t / "foreign", {"run", {}, {}, false}, "is not a cmx output");
  EXPECT_EQ(Get(t / "foreign/notes.txt"), "notes");
  Put(t / "seq/" + std::string(kOutputMarker), "sequence\n");
  Put(t / "seq/rgb.txt", "frames");
  ExpectRefused(t / "seq", {"run", {}, {}, false}, "holds a cmx sequence output");
  EXPECT_EQ(Get(t / "seq/rgb.txt"), "frames");

  fs::create_directory(t / "link_target");
  fs::create_directory_symlink(t / "link_target", t / "link");
  ExpectRefused(t / "link", {"run", {}, {}, true}, "symbolic link");

  // --force replaces a foreign folder.
  {
    StagedOutputDir d(t / "foreign", {"run", {}, {}, true});
    Put(d.file("result.json"), "{}");
    d.Commit();
  }
  EXPECT_FALSE(fs::exists(t / "foreign/notes.txt"));
  EXPECT_TRUE(fs::exists(t / "foreign/result.json"));
}

TEST(OutputDir, ReplacesAnEarlierOutputOfItsKindAndLeavesNothingBeside) {
  TempDir t;
  fs::create_directory(t / "run");  // an empty folder is fine
  for (const char* tag : {"first", "second"}) {
    StagedOutputDir d(t / "run", {"run", {}, {}, false});
    EXPECT_TRUE(fs::exists(t / ".run.lock"));
    Put(d.file("result.json"), tag);
    d.Commit();
  }
  EXPECT_EQ(Get(t / "run/result.json"), "second");
  EXPECT_EQ(Get(t / ("run/" + std::string(kOutputMarker))), "run\n");
  EXPECT_EQ(Leftovers(t.path(), {"run"}), std::vector<std::string>{});
}

TEST(OutputDir, NothingAppearsUntilCommit) {
  TempDir t;
  {
    StagedOutputDir d(t / "run", {"run", {}, {}, false});
    Put(d.file("a.txt"), "x");
    EXPECT_FALSE(fs::exists(t / "run"));
  }
  EXPECT_FALSE(fs::exists(t / "run"));
  EXPECT_EQ(Leftovers(t.path(), {}), std::vector<std::string>{});
  // Parents made for the output go again when it is not committed.
  {
    StagedOutputDir d(t / "new/deeper/run", {"run", {}, {}, false});
  }
  EXPECT_EQ(Leftovers(t.path(), {}), std::vector<std::string>{});
}

TEST(OutputDir, NotCommittedLeavesTheOlderOutput) {
  TempDir t;
  {
    StagedOutputDir d(t / "run", {"run", {}, {}, false});
    Put(d.file("result.json"), "old");
    d.Commit();
  }
  {
    StagedOutputDir d(t / "run", {"run", {}, {}, false});
    Put(d.file("result.json"), "new");
  }  // a later stage failed
  EXPECT_EQ(Get(t / "run/result.json"), "old");
  EXPECT_EQ(Leftovers(t.path(), {"run"}), std::vector<std::string>{});
}

TEST(OutputDir, ASecondWriterIsRefusedNamingTheFirst) {
  TempDir t;
  StagedOutputDir first(t / "run", {"run", {}, {}, false});
  ExpectRefused(t / "run", {"run", {}, {}, false}, "another cmx process (pid " + std::to_string(::getpid()) + ")");
}

TEST(OutputDir, StagingOfADeadWriterIsRemoved) {
  TempDir t;
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);  // a pid that is no longer alive
  const std::string stale = t / ("run.tmp-" + std::to_string(child));
  Put(stale + "/" + kOutputMarker, "run\n");
  Put(t / "run.tmp-notapid/x", "a user's folder");
  Put(t / "run.tmp-1/x", "no marker: not ours");
  {
    StagedOutputDir d(t / "run", {"run", {}, {}, false});
    d.Commit();
  }
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(t / "run.tmp-notapid/x"));
  EXPECT_TRUE(fs::exists(t / "run.tmp-1/x"));
}

// --- the fault-injection build -------------------------------------------------------------

struct Child {
  int status = 0;
  std::string err;
};

// Runs output_fault_helper OUT TAG with `env` ("NAME=value" entries) and waits.
Child RunHelper(const std::string& out, const std::string& tag, const std::vector<std::string>& env = {}) {
  std::string cmd;
  for (const auto& e : env) cmd += e + " ";
  cmd += std::string(CMX_FAULT_HELPER) + " '" + out + "' " + tag + " 2>&1";
  Child c;
  FILE* p = ::popen(cmd.c_str(), "r");
  char buf[512];
  while (size_t n = fread(buf, 1, sizeof buf, p)) c.err.append(buf, n);
  c.status = ::pclose(p);
  return c;
}

// "old" or "new" when every file of the helper's output holds that tag, else "torn"/"missing".
std::string Complete(const std::string& out) {
  if (!fs::exists(out)) return "missing";
  std::string tag;
  for (const char* name : {"a.txt", "b.txt", "c.txt", "d.txt", "e.txt"}) {
    const std::string s = fs::exists(out + "/" + name) ? Get(out + "/" + name) : "";
    if (tag.empty()) tag = s;
    if (s.empty() || s != tag) return "torn";
  }
  return tag.substr(0, tag.size() - 1);
}

bool KilledBy(int status, int sig) {
  // popen runs the command through sh, which reports a signalled child as 128 + signal.
  return (WIFSIGNALED(status) && WTERMSIG(status) == sig) || (WIFEXITED(status) && WEXITSTATUS(status) == 128 + sig);
}

TEST(OutputDirFaults, AKillAtAnyStepOfTheSwapLeavesOldOrNewComplete) {
  struct Case {
    const char* step;
    bool exchange;
    const char* expected;  // at OUT right after the kill
  };
  for (const Case& c : {Case{"before-swap", true, "old"}, Case{"swapped", true, "new"}, Case{"before-swap", false, "old"},
                        Case{"aside", false, "missing"}, Case{"swapped", false, "new"}}) {
    SCOPED_TRACE(std::string(c.step) + (c.exchange ? " (exchange)" : " (aside)"));
    TempDir t;
    const std::string out = t / "out";
    ASSERT_EQ(RunHelper(out, "old").status, 0);
    std::vector<std::string> env = {std::string("CMX_FAULT_AT=") + c.step};
    if (!c.exchange) env.push_back("CMX_FAULT_NO_EXCHANGE=1");
    const Child k = RunHelper(out, "new", env);
    EXPECT_TRUE(KilledBy(k.status, SIGKILL)) << k.status << " " << k.err;
    EXPECT_EQ(Complete(out), c.expected);
    // The next writer finds the killed one's leftovers: restores an output moved aside, removes
    // the rest, and leaves nothing beside its own output.
    {
      StagedOutputDir probe(out, {"test", {}, {}, false});
    }
    EXPECT_EQ(Complete(out), std::string(c.expected) == "missing" ? "old" : c.expected);
    ASSERT_EQ(RunHelper(out, "third").status, 0);
    EXPECT_EQ(Complete(out), "third");
    EXPECT_EQ(Leftovers(t.path(), {"out"}), std::vector<std::string>{});
  }
}

TEST(OutputDirFaults, AConcurrentWriterIsRefusedAndTheFirstFinishes) {
  TempDir t;
  const std::string out = t / "out";
  const std::string cmd = "CMX_TEST_HOLD_MS=3000 " + std::string(CMX_FAULT_HELPER) + " '" + out + "' first";
  FILE* first = ::popen(cmd.c_str(), "r");
  char line[64] = {};
  ASSERT_NE(fgets(line, sizeof line, first), nullptr);  // "staged": it holds the lock now
  const Child second = RunHelper(out, "second");
  EXPECT_NE(second.status, 0);
  EXPECT_NE(second.err.find("another cmx process (pid "), std::string::npos) << second.err;
  EXPECT_EQ(::pclose(first), 0);
  EXPECT_EQ(Complete(out), "first");
}

TEST(OutputDirFaults, AnInterruptRemovesTheStagingAndSaysSo) {
  for (int sig : {SIGINT, SIGTERM}) {
    TempDir t;
    const std::string out = t / "out";
    ASSERT_EQ(RunHelper(out, "old").status, 0);
    const std::string cmd = "exec env CMX_TEST_HOLD_MS=20000 " + std::string(CMX_FAULT_HELPER) + " '" + out + "' new 2>" + (t / "err.txt");
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    // Wait for the staging folder, then interrupt.
    const std::string staging = out + ".tmp-" + std::to_string(pid);
    for (int i = 0; i < 200 && !fs::exists(staging + "/e.txt"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_TRUE(fs::exists(staging + "/e.txt"));
    ::kill(pid, sig);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status)) << status;
    EXPECT_EQ(WEXITSTATUS(status), 128 + sig);
    const std::string err = Get(t / "err.txt");
    EXPECT_NE(err.find("interrupted"), std::string::npos) << err;
    EXPECT_NE(err.find("nothing written"), std::string::npos) << err;
    EXPECT_EQ(Complete(out), "old");
    EXPECT_EQ(Leftovers(t.path(), {"out", "err.txt"}), std::vector<std::string>{});
  }
}

}  // namespace
}  // namespace cmx
