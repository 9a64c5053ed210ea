#include <gtest/gtest.h>

#include "core/check.h"
#include "core/fs.h"
#include "core/options.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

struct DemoOptions {
  double weight = 200;           ///< [-]
  int iterations = 5;            ///< [-]
  bool enabled = true;
  std::string mode = "fast";
  std::vector<int> seed_pixel;   ///< u,v
  std::vector<double> factors = {1.0, 2.0};

  template <class F>
  void ForEachField(F&& f) {
    f("weight", weight, "a weight");
    f("iterations", iterations, "iteration cap");
    f("enabled", enabled, "switch");
    f("mode", mode, "fast | exact");
    f("seed_pixel", seed_pixel, "u,v");
    f("factors", factors, "list");
  }
  void Check() const {
    CheckNonNegative("weight", weight);
    CheckRange("iterations", iterations, 1, 100);
    CheckOneOf("mode", mode, {"fast", "exact"});
  }
};

struct Fixture : ::testing::Test {
  DemoOptions demo;
  OptionSet set;
  Fixture() { set.Add("demo", &demo); }
};

TEST_F(Fixture, SetParsesEveryFieldType) {
  set.Set("demo.weight=50.5");
  set.Set("demo.iterations=7");
  set.Set("demo.enabled=false");
  set.Set("demo.mode=exact");
  set.Set("demo.seed_pixel=10,20");
  set.Set("demo.factors=0.5");
  EXPECT_DOUBLE_EQ(demo.weight, 50.5);
  EXPECT_EQ(demo.iterations, 7);
  EXPECT_FALSE(demo.enabled);
  EXPECT_EQ(demo.mode, "exact");
  EXPECT_EQ(demo.seed_pixel, (std::vector<int>{10, 20}));
  EXPECT_EQ(demo.factors, (std::vector<double>{0.5}));
  set.Set("demo.weight=3");  // an integer is a valid double
  EXPECT_DOUBLE_EQ(demo.weight, 3);
}

TEST_F(Fixture, UnknownKeysAndStagesAreErrors) {
  EXPECT_THROW(set.Set("demo.wieght=1"), std::invalid_argument);
  EXPECT_THROW(set.Set("nope.weight=1"), std::invalid_argument);
  EXPECT_THROW(set.Set("weight=1"), std::invalid_argument);
  EXPECT_THROW(set.ApplyJson(Json::parse(R"({"demo": {"bogus": 1}})"), "x.json"), std::invalid_argument);
}

TEST_F(Fixture, WrongTypesAreErrorsNamingTheKey) {
  try {
    set.Set("demo.iterations=2.5");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("demo.iterations"), std::string::npos) << e.what();
  }
  EXPECT_THROW(set.Set("demo.enabled=yes"), std::invalid_argument);
  EXPECT_THROW(set.Set("demo.weight=abc"), std::invalid_argument);
  EXPECT_THROW(set.Set("demo.seed_pixel=1,x"), std::invalid_argument);
  EXPECT_THROW(set.ApplyJson(Json::parse(R"({"demo": {"mode": 3}})"), "x.json"), std::invalid_argument);
}

TEST_F(Fixture, CheckNamesStageKeyAndRange) {
  set.Set("demo.iterations=0");
  try {
    set.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "demo.iterations must be in [1, 100] (got 0)");
  }
}

TEST_F(Fixture, ConfigFileThenSetOverrides) {
  testing::TempDir dir;
  WriteTextFile(dir / "c.json", R"({"demo": {"weight": 10, "mode": "exact"}})");
  set.ApplyFile(dir / "c.json");
  set.Set("demo.weight=20");
  EXPECT_DOUBLE_EQ(demo.weight, 20);
  EXPECT_EQ(demo.mode, "exact");
  const Json j = set.ToJson();
  EXPECT_DOUBLE_EQ(j["demo"]["weight"].get<double>(), 20);
  EXPECT_EQ(j["demo"]["iterations"].get<int>(), 5);
  // The effective options written out read back to the same values.
  DemoOptions other;
  OptionSet again;
  again.Add("demo", &other);
  again.ApplyJson(j, "effective");
  EXPECT_EQ(again.ToJson(), j);
}

TEST(OptionRoles, MarksThePapersKeysAndLeavesLimitsToTheFullList) {
  DemoOptions demo;
  OptionSet set;
  set.Add("demo", &demo, "", {{"weight"}, {"iterations", "factors"}});
  EXPECT_EQ(set.KeyCount(), 6);
  EXPECT_EQ(set.LimitCount(), 2);
  const std::string full = set.Describe(true), short_list = set.Describe(false);
  EXPECT_NE(full.find("demo.weight = 200.0  [paper] a weight"), std::string::npos) << full;
  EXPECT_NE(full.find("demo.iterations = 5  [limit] iteration cap"), std::string::npos) << full;
  EXPECT_NE(full.find("demo.mode = \"fast\"  fast | exact"), std::string::npos) << full;
  EXPECT_EQ(short_list.find("demo.iterations"), std::string::npos) << short_list;
  EXPECT_EQ(short_list.find("demo.factors"), std::string::npos) << short_list;
  EXPECT_NE(short_list.find("demo.weight = 200.0  [paper]"), std::string::npos) << short_list;
  // A limit is still a key: --set reaches it.
  set.Set("demo.iterations=7");
  EXPECT_EQ(demo.iterations, 7);
}

TEST(OptionRoles, ARoleNamingNoKeyIsAProgrammingError) {
  DemoOptions demo;
  OptionSet set;
  EXPECT_THROW(set.Add("demo", &demo, "", {{"wieght"}, {}}), std::logic_error);
  EXPECT_THROW(set.Add("demo", &demo, "", {{"weight"}, {"weight"}}), std::logic_error);
}

TEST_F(Fixture, MalformedConfigFileNamesTheFile) {
  testing::TempDir dir;
  WriteTextFile(dir / "c.json", "{ not json");
  try {
    set.ApplyFile(dir / "c.json");
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(dir / "c.json"), std::string::npos);
  }
}

}  // namespace
}  // namespace cmx
