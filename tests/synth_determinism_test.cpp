// The same scene and seed give byte-identical sequences, on 1 and on 2 threads (kinect noise on).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "support/temp_dir.h"
#include "synth/synth.h"

namespace cmx::synth {
namespace {

namespace fs = std::filesystem;

std::map<std::string, std::string> ReadTree(const std::string& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    files[fs::relative(e.path(), root).string()] = ss.str();
  }
  return files;
}

Json ReducedScene(int seed) {
  Json scene = LoadSceneFile(std::string(CMX_SOURCE_DIR) + "/scenes/pitcher_flip.json");
  for (const std::string& s : {std::string("image_scale=0.25"), std::string("fps=10"), std::string("frames=12"),
                               std::string("noise=kinect"), "seed=" + std::to_string(seed)})
    ApplySceneOverride(scene, s);
  return scene;
}

TEST(SynthDeterminism, SameSeedSameBytesOnOneAndTwoThreads) {
  cmx::testing::TempDir dir;
  SynthesizeScene(ReducedScene(7), dir / "a", 1, "a");
  SynthesizeScene(ReducedScene(7), dir / "b", 2, "b");
  const auto a = ReadTree(dir / "a"), b = ReadTree(dir / "b");
  ASSERT_GT(a.size(), 40u);
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs";
  }
}

TEST(SynthDeterminism, OtherSeedOtherNoise) {
  cmx::testing::TempDir dir;
  SynthesizeScene(ReducedScene(7), dir / "a", 2, "a");
  SynthesizeScene(ReducedScene(8), dir / "b", 2, "b");
  const auto a = ReadTree(dir / "a"), b = ReadTree(dir / "b");
  int differ = 0;
  for (const auto& [name, bytes] : a)
    if (name.rfind("depth/", 0) == 0 && b.count(name) && bytes != b.at(name)) ++differ;
  EXPECT_GE(differ, 10);
}

}  // namespace
}  // namespace cmx::synth
