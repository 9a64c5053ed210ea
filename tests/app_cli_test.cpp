// The cmx command as users run it: exit codes and messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include "support/real_data.h"
#include "support/temp_dir.h"

namespace {

struct Output {
  int code;
  std::string text;  // stdout and stderr
};

Output RunCmx(const std::string& args) {
  const std::string cmd = std::string(CMX_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string text;
  std::array<char, 4096> buffer;
  while (size_t n = fread(buffer.data(), 1, buffer.size(), pipe)) text.append(buffer.data(), n);
  const int status = pclose(pipe);
  return {WEXITSTATUS(status), text};
}

TEST(Cli, HelpListsSubcommands) {
  for (const char* h : {"--help", "help"}) {
    const Output o = RunCmx(h);
    EXPECT_EQ(o.code, 0) << h;
    EXPECT_NE(o.text.find("info"), std::string::npos) << o.text;
  }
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

}  // namespace
