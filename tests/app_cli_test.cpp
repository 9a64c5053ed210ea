// The cmx command as users run it: exit codes and messages.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/fs.h"
#include "core/npy.h"
#include "support/real_data.h"
#include "support/temp_dir.h"

namespace {

struct Output {
  int code;
  std::string text;  // stdout and stderr
};

// Runs a shell command line; stdout and stderr together.
Output RunShell(const std::string& command) {
  const std::string cmd = "{ " + command + "; } 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string text;
  std::array<char, 4096> buffer;
  while (size_t n = fread(buffer.data(), 1, buffer.size(), pipe)) text.append(buffer.data(), n);
  const int status = pclose(pipe);
  return {WEXITSTATUS(status), text};
}

Output RunCmx(const std::string& args) { return RunShell(std::string(CMX_BINARY) + " " + args); }

TEST(Cli, HelpListsSubcommands) {
  for (const char* h : {"--help", "help"}) {
    const Output o = RunCmx(h);
    EXPECT_EQ(o.code, 0) << h;
    EXPECT_NE(o.text.find("info"), std::string::npos) << o.text;
  }
}

// Counts the "  stage.key = value" lines of a listing.
int KeyLines(const std::string& text) {
  int n = 0;
  size_t at = 0;
  while ((at = text.find("\n  ", at)) != std::string::npos) {
    at += 3;
    const size_t eol = text.find('\n', at), eq = text.find(" = ", at);
    if (eq < eol && text.substr(at, eq - at).find('.') != std::string::npos && text[at] != '-') ++n;
  }
  return n;
}

TEST(Cli, RunHelpListsTheKeysAUserSetsAndOptionsListsAll) {
  const Output help = RunCmx("run --help");
  ASSERT_EQ(help.code, 0) << help.text;
  const int shown = KeyLines(help.text);
  EXPECT_GE(shown, 40) << help.text;
  EXPECT_LE(shown, 70) << help.text;
  EXPECT_NE(help.text.find("nonrigid.stiffness_weight = 200.0  [paper]"), std::string::npos) << help.text;
  EXPECT_EQ(help.text.find("nonrigid.damping"), std::string::npos) << "a limit in the short list";

  const Output all = RunCmx("options");
  ASSERT_EQ(all.code, 0) << all.text;
  EXPECT_NE(all.text.find("nonrigid.damping = 1e-06  [limit]"), std::string::npos) << all.text;
  const Output json = RunCmx("options --json --set nonrigid.stiffness_weight=50");
  ASSERT_EQ(json.code, 0) << json.text;
  int keys = 0;
  for (size_t at = 0; (at = json.text.find("\n    \"", at)) != std::string::npos; ++at) ++keys;
  EXPECT_EQ(KeyLines(all.text), keys) << "cmx options lists every key";
  EXPECT_NE(json.text.find("\"stiffness_weight\": 50.0"), std::string::npos) << json.text;

  // The JSON is a config file that --config reads back.
  const cmx::testing::TempDir t;
  const std::string config = t / "options.json";
  std::ofstream(config) << json.text;
  const Output back = RunCmx("options --config " + config);
  ASSERT_EQ(back.code, 0) << back.text;
  EXPECT_NE(back.text.find("nonrigid.stiffness_weight = 50.0"), std::string::npos) << back.text;
}

TEST(Cli, VersionPrintsVersion) {
  const Output o = RunCmx("version");
  EXPECT_EQ(o.code, 0);
  EXPECT_EQ(o.text.rfind("cmx ", 0), 0u) << o.text;
}

TEST(Cli, UnknownSubcommandFails) {
  const Output o = RunCmx("frobnicate");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("frobnicate"), std::string::npos) << o.text;
}

TEST(Cli, InfoSummarizesARecording) {
  CMX_REQUIRE_REAL_DATA();
  const Output o = RunCmx(std::string("info ") + CMX_SHARED_DATA + "/real/pcl_grabber_static");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("frames          3"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("640 x 480"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("ground truth    no"), std::string::npos) << o.text;
  // Without camera.json and without input.intrinsics: one warning naming the defaults used.
  const Output tum = RunCmx(std::string("info ") + CMX_SHARED_DATA + "/real/tum_fr2_desk_pair");
  EXPECT_EQ(tum.code, 0) << tum.text;
  EXPECT_NE(tum.text.find("no camera.json and no input.intrinsics: using the TUM defaults fx 525 fy 525 cx 319.5 cy 239.5"),
            std::string::npos) << tum.text;
  const Output given = RunCmx(std::string("info ") + CMX_SHARED_DATA + "/real/tum_fr2_desk_pair --set input.intrinsics=520.9,521,325.1,249.7");
  EXPECT_EQ(given.text.find("TUM defaults"), std::string::npos) << given.text;
}

// A static scene seen by a hand-held camera: the whole scene moves with the camera, which is
// not the actor, and neither are the patches the tracker left behind (the depth shows them
// where the camera's motion puts them): no actor found.
TEST(Cli, RunOnAMovingCameraDoesNotCallTheSceneTheActor) {
  CMX_REQUIRE_REAL_DATA();
  cmx::testing::TempDir t;
  for (const std::string folder : {"pcl_grabber_static", "tum_fr2_desk_pair"}) {
    const std::string intrinsics = folder == "tum_fr2_desk_pair" ? " --set input.intrinsics=520.9,521,325.1,249.7" : "";
    const Output o = RunCmx("run " + std::string(CMX_SHARED_DATA) + "/real/" + folder + " --out " + (t / folder) + intrinsics);
    EXPECT_EQ(o.code, 0) << o.text;
    EXPECT_NE(o.text.find("most of the scene moves together"), std::string::npos) << o.text;
    const cmx::Json r = cmx::ReadJsonFile(t / folder + "/result.json");
    EXPECT_EQ(r["actor"]["points"], 0) << folder << ": " << r["actor"]["points"] << " of " << r["model_points"]
                                       << " points called the actor";
    EXPECT_EQ(r["actor"]["rule"], "none") << folder;
    EXPECT_TRUE(r["analysis"].contains("no_actor")) << folder;
    EXPECT_TRUE(r["interactions"].empty()) << folder;
  }
}

TEST(Cli, InfoOnMissingFolderFailsNamingIt) {
  const Output o = RunCmx("info /nonexistent/seq");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("/nonexistent/seq"), std::string::npos) << o.text;
}

TEST(Cli, BadOptionValueFailsNamingTheKey) {
  CMX_REQUIRE_REAL_DATA();
  const std::string seq = std::string(CMX_SHARED_DATA) + "/real/pcl_grabber_static";
  Output o = RunCmx("info " + seq + " --set input.depth_scale=-1");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("input.depth_scale"), std::string::npos) << o.text;
  o = RunCmx("info " + seq + " --set input.no_such_key=1");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("input.no_such_key"), std::string::npos) << o.text;
}


// --- outputs: checked before any work, never an input, never "." or "/" ----------------------

namespace outputs {

namespace fs = std::filesystem;
using cmx::testing::TempDir;

// A small synthesized sequence in a fresh folder.
class CliOutputs : public ::testing::Test {
 protected:
  void SetUp() override {
    seq_ = t_ / "d/seq";
    const Output o = RunCmx("synth " + std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json --out " + seq_ +
                            " --threads 1 --set scene.image_scale=0.125 --set scene.frames=3");
    ASSERT_EQ(o.code, 0) << o.text;
  }
  // The sequence is still whole.
  void ExpectSequenceIntact() const {
    EXPECT_TRUE(fs::exists(seq_ + "/associations.txt"));
    EXPECT_TRUE(fs::exists(seq_ + "/camera.json"));
    EXPECT_EQ(std::distance(fs::directory_iterator(seq_ + "/rgb"), fs::directory_iterator{}), 3);
  }
  static void ExpectRefused(const Output& o, const std::string& fragment) {
    EXPECT_EQ(o.code, 1) << o.text;
    EXPECT_NE(o.text.find(fragment), std::string::npos) << o.text;
    EXPECT_EQ(o.text.find("tracking"), std::string::npos) << "refused only after the work: " << o.text;
  }
  TempDir t_;
  std::string seq_;
};

TEST_F(CliOutputs, RunIntoItsOwnInputIsRefused) {
  ExpectRefused(RunCmx("run " + seq_ + " --out " + seq_), "is the input");
  ExpectRefused(RunCmx("run " + seq_ + " --out " + seq_ + " --force"), "is the input");
  ExpectRefused(RunCmx("run " + seq_ + " --out " + t_ / "d"), "contains the input");
  ExpectRefused(RunCmx("run " + seq_ + " --out " + seq_ + "/run"), "lies inside the input");
  ExpectSequenceIntact();
}

TEST_F(CliOutputs, RunIntoTheCurrentFolderOrRootIsRefused) {
  std::ofstream(t_ / "keep.txt") << "mine";
  ExpectRefused(RunCmx("run " + seq_ + " --out . --force"), "current folder");  // the test runs in the build tree
  const std::string in_w = "cd " + t_.path() + " && " + std::string(CMX_BINARY) + " run " + seq_ + " --out . --force 2>&1";
  EXPECT_NE(std::system(in_w.c_str()), 0);
  EXPECT_TRUE(fs::exists(t_ / "keep.txt"));
  ExpectRefused(RunCmx("run " + seq_ + " --out / --force"), "current folder");
  ExpectRefused(RunCmx("run " + seq_ + " --out ''"), "empty");
  ExpectSequenceIntact();
}

TEST_F(CliOutputs, ExistingFilesAndForeignFoldersAreKept) {
  std::ofstream(t_ / "file") << "a file";
  ExpectRefused(RunCmx("run " + seq_ + " --out " + t_ / "file"), "not a folder");
  ExpectRefused(RunCmx("run " + seq_ + " --out " + t_ / "file/run"), "cannot create its parent folder");
  fs::create_directories(t_ / "foreign");
  std::ofstream(t_ / "foreign/notes.txt") << "notes";
  ExpectRefused(RunCmx("run " + seq_ + " --out " + t_ / "foreign"), "is not a cmx output");
  // A cmx sequence is not a run folder (nor the other way round).
  fs::create_directories(t_ / "other");
  ASSERT_EQ(RunCmx("synth " + std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json --out " + t_ / "other/seq2" +
                   " --threads 1 --set scene.image_scale=0.125 --set scene.frames=3").code, 0);
  ExpectRefused(RunCmx("run " + seq_ + " --out " + t_ / "other/seq2"), "holds a cmx sequence output");
  EXPECT_EQ(fs::file_size(t_ / "file"), 6u);  // "a file", untouched
  EXPECT_TRUE(fs::exists(t_ / "foreign/notes.txt"));
  EXPECT_TRUE(fs::exists(t_ / "other/seq2/associations.txt"));
}

TEST_F(CliOutputs, SynthNeverReplacesItsSceneOrAForeignFolder) {
  const std::string scene = t_ / "scenes/my.json";
  fs::create_directories(t_ / "scenes");
  fs::copy_file(std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json", scene);
  Output o = RunCmx("synth " + scene + " --out " + t_ / "scenes");
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("contains the input"), std::string::npos) << o.text;
  EXPECT_TRUE(fs::exists(scene));
  o = RunCmx("synth " + scene + " --out " + t_ / "d");  // holds the sequence, no marker of its own
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.text.find("is not a cmx output"), std::string::npos) << o.text;
  ExpectSequenceIntact();
  // An earlier sequence is replaced.
  o = RunCmx("synth " + scene + " --out " + seq_ + " --threads 1 --set scene.image_scale=0.125 --set scene.frames=4");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_EQ(std::distance(fs::directory_iterator(seq_ + "/rgb"), fs::directory_iterator{}), 4);
}

TEST_F(CliOutputs, AFailedWriteCommitsNothing) {
  // Every file over 1 KiB fails to write (EFBIG; the signal is ignored, as on a full disk). The
  // PNGs come first without ground truth: 28db13e committed them cut at 1 KiB, with exit 0.
  const std::string cmd = "trap '' XFSZ; ulimit -f 1; " + std::string(CMX_BINARY) + " synth " + std::string(CMX_SOURCE_DIR) +
                          "/scenes/drawer_open.json --out " + t_ / "seq_full" +
                          " --threads 1 --set scene.image_scale=0.25 --set scene.frames=3 --set synth.groundtruth=false";
  const Output o = RunShell("bash -c \"" + cmd + "\"");
  EXPECT_NE(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("write failed"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(t_ / "seq_full"));
  for (const auto& e : fs::directory_iterator(t_.path()))
    EXPECT_EQ(e.path().filename().string().find("seq_full"), std::string::npos) << e.path();
}

TEST_F(CliOutputs, AnInterruptedSynthLeavesTheOlderSequence) {
  // cmx synth into the existing sequence, interrupted once it has written frames.
  const std::string cmd = "exec " + std::string(CMX_BINARY) + " synth " + std::string(CMX_SOURCE_DIR) +
                          "/scenes/drawer_open.json --out " + seq_ + " --threads 1 --set scene.image_scale=0.5 2>" + t_ / "err.txt";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const std::string staging = seq_ + ".tmp-" + std::to_string(pid);  // the re-executed cmx keeps the pid
  bool started = false;
  for (int i = 0; i < 1500 && !started; ++i) {
    std::error_code ec;
    started = fs::exists(staging + "/rgb", ec) && !fs::is_empty(staging + "/rgb", ec);
    if (!started) ::usleep(20000);
  }
  ASSERT_TRUE(started) << "no frame written within 30 s";
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << status;
  EXPECT_EQ(WEXITSTATUS(status), 130);
  std::ifstream in(t_ / "err.txt");
  const std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(err.find("interrupted"), std::string::npos) << err;
  EXPECT_NE(err.find("nothing written"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(staging));
  ExpectSequenceIntact();
}

TEST_F(CliOutputs, ThreadCountsOutsideTheMachineAreRefused) {
  for (const char* bad : {"100000", "-5"}) {
    Output o = RunCmx("run " + seq_ + " --out " + t_ / "run" + " --threads " + bad);
    EXPECT_EQ(o.code, 1) << o.text;
    EXPECT_NE(o.text.find("threads must be in [0, "), std::string::npos) << o.text;
    o = RunCmx("synth " + std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json --out " + t_ / "s" + " --threads " + bad);
    EXPECT_EQ(o.code, 1) << o.text;
    EXPECT_NE(o.text.find("threads must be in [0, "), std::string::npos) << o.text;
    o = RunCmx("synth " + std::string(CMX_SOURCE_DIR) + "/scenes/drawer_open.json --out " + t_ / "s" + " --set synth.threads=" + bad);
    EXPECT_EQ(o.code, 1) << o.text;
    EXPECT_NE(o.text.find("synth.threads must be in [0, "), std::string::npos) << o.text;
  }
  EXPECT_FALSE(fs::exists(t_ / "run"));
  EXPECT_FALSE(fs::exists(t_ / "s"));
}

TEST_F(CliOutputs, OptionValuesOutsideTheirRangeAreRefused) {
  for (const char* set : {"model.voxel_size=1e-30", "nonrigid.stiffness_weight=inf", "nonrigid.stiffness_weight=nan",
                          "model.max_depth=1e300"}) {
    const Output o = RunCmx("run " + seq_ + " --out " + t_ / "run" + " --set " + set);
    EXPECT_EQ(o.code, 1) << set << ": " << o.text;
    const std::string key = std::string(set).substr(0, std::string(set).find('='));
    EXPECT_NE(o.text.find(key), std::string::npos) << o.text;
  }
  std::ofstream(t_ / "dup.json") << R"({"nonrigid": {"stiffness_weight": 100, "stiffness_weight": 200}})";
  const Output o = RunCmx("run " + seq_ + " --out " + t_ / "run" + " --config " + t_ / "dup.json");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("'stiffness_weight' appears more than once"), std::string::npos) << o.text;
  EXPECT_FALSE(fs::exists(t_ / "run"));
}

// cmx track: the tracking alone, in a RUN/ that cmx eval scores (labels all 0, no interaction).
TEST_F(CliOutputs, TrackWritesATrackingThatEvalScores) {
  const std::string run = t_ / "track";
  const Output o = RunCmx("track " + seq_ + " --out " + run + " --threads 1");
  ASSERT_EQ(o.code, 0) << o.text;
  const cmx::Json result = cmx::ReadJsonFile(run + "/result.json");
  EXPECT_EQ(result["analysis"]["status"], "not run");
  EXPECT_EQ(result["sequence"]["frames"], 3);
  EXPECT_TRUE(result["interactions"].empty());
  const cmx::NpyArray labels = cmx::ReadNpy(run + "/labels.npy");
  ASSERT_EQ(labels.shape.size(), 1u);
  EXPECT_EQ(labels.shape[0], static_cast<size_t>(result["model_points"].get<int>()));
  for (uint8_t l : labels.u8) ASSERT_EQ(l, 0);
  EXPECT_EQ(cmx::ReadNpy(run + "/trajectories.npy").shape[0], 3u);
  const Output e = RunCmx("eval " + seq_ + " " + run);
  ASSERT_EQ(e.code, 0) << e.text;
  EXPECT_TRUE(cmx::ReadJsonFile(run + "/metrics.json").contains("tracking_epe_mm"));
  // One frame is not a tracking: refused, nothing written.
  const Output one = RunCmx("track " + seq_ + " --out " + t_ / "one" + " --frames 2:");
  EXPECT_EQ(one.code, 1) << one.text;
  EXPECT_NE(one.text.find("too short"), std::string::npos) << one.text;
  EXPECT_FALSE(fs::exists(t_ / "one"));
}

// A stage after the tracking fails (a seed pixel the user gave finds no model point): cmx run
// exits 1 naming the stage, and RUN/ holds the tracking with result.json saying what failed.
TEST_F(CliOutputs, AFailedStageAfterTrackingKeepsTheTracking) {
  const std::string run = t_ / "run";
  const Output o = RunCmx("run " + seq_ + " --out " + run + " --threads 1 --set actor.seed_pixel=1,0" +
                          " --set actor.seed_max_pixel_distance=0");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("the actor stage failed"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("the tracking is in " + run), std::string::npos) << o.text;
  ASSERT_TRUE(fs::exists(run + "/trajectories.npy")) << o.text;
  const cmx::Json result = cmx::ReadJsonFile(run + "/result.json");
  EXPECT_EQ(result["analysis"]["status"], "failed");
  EXPECT_EQ(result["analysis"]["failed_stage"], "actor");
  EXPECT_NE(result["analysis"]["error"].get<std::string>().find("no model point within"), std::string::npos);
  EXPECT_EQ(RunCmx("eval " + seq_ + " " + run).code, 0);  // the kept tracking is a run eval reads
}

}  // namespace outputs

}  // namespace
