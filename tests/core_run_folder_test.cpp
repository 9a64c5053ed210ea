// RUN/ written and read by its one owner (core/run_folder.h): a round trip, and each file or
// field that breaks the folder's own consistency named in the error.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <string>

#include "core/fs.h"
#include "core/npy.h"
#include "core/run_folder.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

using testing::TempDir;

// A run of 4 frames starting at sequence frame 2, 6 model points, one interaction (frames 3..4).
RunFolder SmallRun() {
  RunFolder run;
  for (int i = 0; i < 6; ++i) {
    run.model.points.emplace_back(0.1f * i, 0.0f, 1.0f);
    run.model.normals.emplace_back(0.0f, 0.0f, -1.0f);
    run.model.colors.emplace_back(0.5f, 0.25f, 0.125f);
    run.model.pixels.emplace_back(10 + i, 20);
  }
  run.labels = {0, 0, 1, 1, 2, 2};
  run.first_frame = 2;
  run.trajectories = PointTrajectories(4, 6);
  for (int t = 0; t < 4; ++t)
    for (int i = 0; i < 6; ++i) run.trajectories.at(t, i) = run.model.points[i] + Eigen::Vector3f(0, 0.01f * t * (i >= 4), 0);
  RunInteraction it;
  it.number = 1;
  for (int f = 3; f <= 4; ++f) {
    StampedPose c;
    c.timestamp = 0.1 * f;
    c.pose.translation() = Eigen::Vector3d(0.4, 0.01 * f, 1.0);
    it.contact.push_back(c);
    StampedPose p = c;
    p.pose.translation() = Eigen::Vector3d(0, 0.01 * (f - 3), 0);
    it.poses.push_back(p);
  }
  it.cluster = {0, 0, 0, 0, 1, 0};
  run.interactions.push_back(it);
  run.result = {{"sequence", {{"frames", 4}, {"first_frame", 2}, {"sequence_frames", 9}, {"timestamps", {0.2, 0.3, 0.4, 0.5}}}},
                {"model_points", 6},
                {"interactions", Json::array({{{"onset_frame", 3}, {"offset_frame", 4}, {"label", 2},
                                               {"contact_file", run_file::Contact(1)}, {"poses_file", run_file::ObjectPoses(1)}}})}};
  return run;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(RunFolder, WhatIsWrittenIsReadBack) {
  TempDir dir;
  const RunFolder run = SmallRun();
  WriteRunFolderFiles(dir.path(), run);
  for (const std::string name : {"result.json", "model.ply", "trajectories.npy", "labels.npy", "contact_1.txt",
                                 "object_1_poses.txt", "object_1_cluster.npy"})
    EXPECT_TRUE(PathExists(dir / name)) << name;
  const RunFolder back = ReadRunFolder(dir.path());
  EXPECT_EQ(back.result, run.result);
  EXPECT_EQ(back.model.points, run.model.points);
  EXPECT_EQ(back.model.pixels, run.model.pixels);
  EXPECT_EQ(back.labels, run.labels);
  EXPECT_EQ(back.trajectories.positions, run.trajectories.positions);
  EXPECT_EQ(back.first_frame, 2);
  EXPECT_EQ(back.last_frame(), 5);
  EXPECT_EQ(back.sequence_frames, 9);
  EXPECT_EQ(back.timestamps, (std::vector<double>{0.2, 0.3, 0.4, 0.5}));
  ASSERT_EQ(back.interactions.size(), 1u);
  const RunInteraction& it = back.interactions[0];
  EXPECT_EQ(it.number, 1);
  EXPECT_EQ(it.onset_frame, 3);
  EXPECT_EQ(it.offset_frame, 4);
  EXPECT_EQ(it.label, 2);
  EXPECT_TRUE(it.has_contact && it.has_poses);
  ASSERT_EQ(it.poses.size(), 2u);
  EXPECT_NEAR(it.poses[1].pose.translation().y(), 0.01, 1e-6);
  EXPECT_EQ(it.cluster, run.interactions[0].cluster);
  // Without a cluster pattern the masks are not read; absent TUM files are reported, not fatal.
  std::filesystem::remove(dir / "contact_1.txt");
  const RunFolder partial = ReadRunFolder(dir.path(), "");
  EXPECT_TRUE(partial.interactions[0].cluster.empty());
  EXPECT_FALSE(partial.interactions[0].has_contact);
  EXPECT_TRUE(partial.interactions[0].has_poses);
}

TEST(RunFolder, DefaultsOfAMinimalResult) {
  TempDir dir;
  RunFolder run = SmallRun();
  run.first_frame = 0;
  run.result = {{"sequence", {{"frames", 4}}}, {"interactions", Json::array({{{"onset_frame", 1}, {"offset_frame", 2}}})}};
  WriteRunFolderFiles(dir.path(), run);
  const RunFolder back = ReadRunFolder(dir.path());
  EXPECT_EQ(back.first_frame, 0);
  EXPECT_EQ(back.sequence_frames, -1);
  EXPECT_TRUE(back.timestamps.empty());
  ASSERT_EQ(back.interactions.size(), 1u);
  EXPECT_EQ(back.interactions[0].label, 2);
  EXPECT_EQ(back.interactions[0].contact_file, "contact_1.txt");
  EXPECT_EQ(back.interactions[0].poses_file, "object_1_poses.txt");
}

// Each broken item, written over a good folder: the error names the file (and the field).
TEST(RunFolder, InconsistentFoldersAreRefusedNamingTheFile) {
  TempDir dir;
  auto error = [&](const std::function<void(RunFolder&)>& edit, const std::function<void()>& after = {}) {
    std::filesystem::remove_all(dir.path());
    std::filesystem::create_directories(dir.path());
    RunFolder run = SmallRun();
    edit(run);
    WriteRunFolderFiles(dir.path(), run);
    if (after) after();
    return ErrorOf([&] { ReadRunFolder(dir.path()); });
  };
  auto expect = [](const std::string& e, const std::string& file, const std::string& what) {
    EXPECT_NE(e.find(file), std::string::npos) << e;
    EXPECT_NE(e.find(what), std::string::npos) << e;
  };
  const std::string result = dir / "result.json";
  expect(error([](RunFolder&) {}, [&] { std::filesystem::remove(dir / "labels.npy"); }), dir / "labels.npy", "missing");
  expect(error([](RunFolder& r) { r.result.erase("sequence"); }), result, "missing object \"sequence\"");
  expect(error([](RunFolder& r) {
           r.result["sequence"]["frames"] = 5;
           r.result["sequence"].erase("timestamps");
         }),
         dir / "trajectories.npy", "[5, 6, 3]");
  expect(error([](RunFolder& r) { r.result["sequence"]["frames"] = 4294967300LL; }), result, "sequence.frames");
  expect(error([](RunFolder& r) { r.result["sequence"]["timestamps"] = {0.2}; }), result, "sequence.timestamps must hold");
  expect(error([](RunFolder& r) { r.result["model_points"] = 7; }), dir / "model.ply", "model_points = 7");
  expect(error([](RunFolder&) {}, [&] { WriteNpyUint8(dir / "labels.npy", {0, 1, 2, 2, 0}, {5}); }), dir / "labels.npy",
         "uint8 [points] with points = 6");
  expect(error([](RunFolder& r) { r.trajectories.at(2, 3).x() = NAN; }), dir / "trajectories.npy", "frame 2, point 3");
  expect(error([](RunFolder& r) { r.result["interactions"][0]["offset_frame"] = 6; }), result, "outside the run's frames 2..5");
  expect(error([](RunFolder& r) { r.result["interactions"][0]["onset_frame"] = 1; }), result, "outside the run's frames 2..5");
  expect(error([](RunFolder& r) { r.result["interactions"][0]["label"] = 1; }), result, "interactions[0].label");
  expect(error([](RunFolder& r) { r.result["interactions"][0].erase("onset_frame"); }), result, "lacks onset_frame");
  expect(error([](RunFolder& r) { r.result["interactions"] = 3; }), result, "\"interactions\" must be an array");
  expect(error([](RunFolder& r) { r.interactions[0].cluster.pop_back(); }), dir / "object_1_cluster.npy", "uint8 mask [6]");
  expect(error([](RunFolder& r) { r.model.pixels.clear(); }), dir / "model.ply", "lacks the per-point source pixel");
  expect(error([](RunFolder& r) { r.first_rows = {0, 0, 0, 0, 1, 4}; }), dir / "model.ply",
         "point 5 has first_row 4 outside the trajectories' rows 0..3");
  expect(ErrorOf([&] { ReadRunFolder(dir / "nothing"); }), dir / "nothing", "not a folder");
}

}  // namespace
}  // namespace cmx
