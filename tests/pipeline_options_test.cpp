// Every pipeline stage is bound under its name; bad values are rejected naming the key.
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "pipeline.h"

namespace cmx {
namespace {

TEST(PipelineOptions, StagesAndKeys) {
  PipelineOptions o;
  OptionSet set;
  BindOptions(set, o);
  for (const char* s : {"input", "model", "frames", "actor", "contact", "object", "run"}) EXPECT_TRUE(set.HasStage(s)) << s;
#if CMX_HAVE_TRACKER
  EXPECT_TRUE(set.HasStage("nonrigid"));
#endif
  const Json j = set.ToJson();
  EXPECT_EQ(j["model"]["voxel_size"], 0.01);  // the model is downsampled by default
  EXPECT_EQ(j["object"]["min_inlier_fraction"], 1.0);  // the paper's intersection
  set.Set("object.similarity_sigma=0.02");
  set.Set("actor.seed_pixel=10,20");
  set.Set("run.seed=7");
  EXPECT_EQ(o.object.similarity_sigma, 0.02);
  EXPECT_EQ(o.actor.seed_pixel, (std::vector<int>{10, 20}));
  EXPECT_EQ(o.run.seed, 7ul);
  set.Check();
}

// Every number option has a bounded range: an absurd value (a radius of 1e300 m would make an
// all-pairs graph, 2^31 k-means restarts a hang, a weight of 1e300 an inf) is refused by Check(),
// naming the key. Seeds and the frame range are any integer / checked against the sequence.
TEST(PipelineOptions, EveryNumberOptionRefusesAbsurdValues) {
  const std::set<std::string> unbounded = {"run.seed", "robot.seed", "run.first_frame", "run.end_frame"};
  PipelineOptions defaults;
  OptionSet all;
  BindOptions(all, defaults);
  int probed = 0;
  const Json keys_of_stages = all.ToJson();
  for (const auto& [stage, keys] : keys_of_stages.items())
    for (const auto& [key, value] : keys.items()) {
      const std::string name = stage + "." + key;
      if (!value.is_number() || unbounded.count(name)) continue;
      const bool integer = value.is_number_integer();
      for (const char* v : integer ? std::vector<const char*>{"2147483647", "-2147483647"} : std::vector<const char*>{"1e300", "-1e300"}) {
        PipelineOptions o;
        OptionSet set;
        BindOptions(set, o);
        try {
          set.Set(name + "=" + v);
          set.Check();
          ADD_FAILURE() << name << "=" << v << " accepted";
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << name << ": " << e.what();
        }
      }
      ++probed;
    }
  EXPECT_GT(probed, 100);
}

TEST(PipelineOptions, BadValuesNameTheKey) {
  // The message starts with the full key, named once ("nonrigid.x", not "nonrigid.nonrigid.x").
  auto expect_error = [](const std::string& assignment, const std::string& key) {
    PipelineOptions o;
    OptionSet set;
    BindOptions(set, o);
    try {
      set.Set(assignment);
      set.Check();
      FAIL() << assignment << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.find(key), 0u) << what;
      const std::string stage = key.substr(0, key.find('.') + 1);
      EXPECT_EQ(what.find(stage + stage), std::string::npos) << what;
    }
  };
  expect_error("contact.exit_threshold=0.001", "contact.exit_threshold");
  expect_error("object.min_inlier_fraction=1.5", "object.min_inlier_fraction");
  expect_error("object.track_max_distance=0", "object.track_max_distance");
  expect_error("actor.rule=colour", "actor.rule");
  expect_error("actor.seed_pixel=1,2,3", "actor.seed_pixel");
  expect_error("run.end_frame=0", "run.end_frame");
  expect_error("nonrigid.occlusion_margin=-1", "nonrigid.occlusion_margin");
  PipelineOptions o;
  OptionSet set;
  BindOptions(set, o);
  try {
    set.Set("object.no_such_key=1");
    FAIL() << "unknown key accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("object.no_such_key"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cmx
