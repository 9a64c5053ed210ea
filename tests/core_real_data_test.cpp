// Captured recordings (../shared/data/real): they load and back-project to plausible geometry.
#include <gtest/gtest.h>

#include "core/backproject.h"
#include "core/sequence.h"
#include "support/real_data.h"

namespace cmx {
namespace {

struct Expect {
  const char* folder;
  double zmin, zmax;  // from the data README
};

class RealData : public ::testing::TestWithParam<Expect> {};

TEST_P(RealData, BackProjectsToPlausibleGeometryWithNormalsFacingTheCamera) {
  CMX_REQUIRE_REAL_DATA();
  const Expect e = GetParam();
  SequenceInputOptions input;
  if (std::string(e.folder) == "tum_fr2_desk_pair") input.intrinsics = {520.9, 521.0, 325.1, 249.7};
  RgbdSequenceReader seq(std::string(CMX_SHARED_DATA) + "/real/" + e.folder, input.ToOpenOptions());
  const RgbdFrame frame = seq.ReadFrame(0);
  const PointCloud cloud = BackProjectFrame(frame, seq.camera());
  EXPECT_GT(cloud.size(), 100000u);
  size_t facing = 0;
  float zmin = 1e9f, zmax = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    facing += cloud.normals[i].dot(cloud.points[i]) < 0;
    EXPECT_NEAR(cloud.normals[i].norm(), 1.f, 1e-4);
    zmin = std::min(zmin, cloud.points[i].z());
    zmax = std::max(zmax, cloud.points[i].z());
  }
  EXPECT_EQ(facing, cloud.size());
  EXPECT_GT(zmin, e.zmin - 0.1);
  EXPECT_LT(zmax, e.zmax + 0.1);
}

INSTANTIATE_TEST_SUITE_P(Recordings, RealData,
                         ::testing::Values(Expect{"pcl_grabber_static", 0.67, 1.73}, Expect{"pcl_five_people", 1.8, 9.8},
                                           Expect{"tum_fr2_desk_pair", 0.5, 10.5}),
                         [](const auto& info) { return std::string(info.param.folder); });

}  // namespace
}  // namespace cmx
