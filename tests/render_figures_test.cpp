// cmx render on a small synthetic run (SEQ/ + RUN/ written in the test): the figures exist with
// the requested size, the actor's color is where the actor projects and nowhere else, the
// contact marker sits on the projected contact point, renders repeat exactly, bad input fails
// with a message naming the file.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>

#include "core/fs.h"
#include "core/image_io.h"
#include "core/trajectory_io.h"
#include "render/figures.h"
#include "render/panels.h"
#include "support/synthetic_run.h"
#include "support/temp_dir.h"

namespace cmx {
namespace {

using testing::TempDir;

bool Is(const uint8_t* p, Rgb8 c) { return p[0] == c[0] && p[1] == c[1] && p[2] == c[2]; }

struct Fixture {
  TempDir tmp;
  std::string run, seq;
  SyntheticRun truth;
  Fixture(SyntheticRunSpec spec = {}) : run(tmp / "run"), seq(tmp / "seq") { truth = WriteSyntheticRun(run, seq, spec); }
};

// Views at the sensor itself, panel = sensor image: panel pixels are the sensor's pixels.
RenderOptions SensorViewOptions(const SyntheticRun& t) {
  RenderOptions o;
  o.width = t.camera.width;
  o.height = t.camera.height;
  o.gutter = 3;
  o.look_at = {0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1};
  o.fov_deg = 2.0 * std::atan(0.5 * t.camera.width / t.camera.fx) * 180.0 / M_PI;
  o.overlay_alpha = 1.0;
  o.depth_shading = 0;
  o.point_size = 3;
  o.overlay_point_size = 3;
  return o;
}

// The panel (col, row) of a figure as its own image.
ColorImage Panel(const ColorImage& fig, int col, int row, const RenderOptions& o) {
  ColorImage p(o.width, o.height);
  for (int v = 0; v < o.height; ++v)
    for (int u = 0; u < o.width; ++u)
      std::copy(fig.at(col * (o.width + o.gutter) + u, row * (o.height + o.gutter) + v),
                fig.at(col * (o.width + o.gutter) + u, row * (o.height + o.gutter) + v) + 3, p.at(u, v));
  return p;
}

TEST(RenderFigures, WritesEveryFigureWithTheRequestedSize) {
  Fixture fx;
  RenderOptions o;
  o.width = 200;
  o.height = 150;
  o.gutter = 4;
  const std::string out = fx.tmp / "fig";
  const RenderRunResult r = RenderRun(fx.run, fx.seq, out, o);
  const ColorImage tracking = ReadColorPng(out + "/tracking_1.png");
  // The panels, then the legend below them.
  EXPECT_EQ(tracking.width, 3 * 200 + 2 * 4);
  EXPECT_EQ(tracking.height, 3 * 150 + 2 * 4 + kLegendHeight);
  const ColorImage seg = ReadColorPng(out + "/segmentation_1.png");
  EXPECT_EQ(seg.width, 3 * 200 + 2 * 4);
  EXPECT_EQ(seg.height, 150 + kLegendHeight);
  const ColorImage pose = ReadColorPng(out + "/pose_1.png");
  EXPECT_EQ(pose.width, 4 * 200 + 3 * 4);
  EXPECT_EQ(pose.height, 150 + kLegendHeight);
  // Every panel has its title: the caption band darkens its top-left corner and holds white text.
  for (const auto& [fig, cols] : {std::make_pair(&tracking, 3), std::make_pair(&seg, 3), std::make_pair(&pose, 4)})
    for (int c = 0; c < cols; ++c) {
      const ColorImage p = Panel(*fig, c, 0, o);
      int white = 0;
      for (int v = 0; v < 14; ++v)
        for (int u = 0; u < 60; ++u) white += p.at(u, v)[0] > 200 && p.at(u, v)[1] > 200 && p.at(u, v)[2] > 200;
      EXPECT_GT(white, 10) << "panel " << c << " of a " << cols << "-panel figure (" << fig->height << " high) has no caption";
    }
  for (int f = 0; f < fx.truth.frames; ++f) {
    char name[64];
    std::snprintf(name, sizeof(name), "/overlay/%06d.png", f);
    const ColorImage ov = ReadColorPng(out + name);
    EXPECT_EQ(ov.width, fx.truth.camera.width);
    EXPECT_EQ(ov.height, fx.truth.camera.height);
  }
  EXPECT_TRUE(PathExists(out + "/figures.json"));
  const Json manifest = ReadJsonFile(out + "/figures.json");
  EXPECT_EQ(manifest["parameters"]["render"]["width"].get<int>(), 200);
  EXPECT_EQ(r.files.size(), 3u + fx.truth.frames + (PathExists(out + "/overlay.mp4") ? 1 : 0));
  // Rendered panels are not empty: the automatic framing puts the model in view.
  const ColorImage view1 = Panel(tracking, 1, 1, o);
  int drawn = 0;
  for (size_t i = 0; i < view1.data.size(); i += 3) drawn += !Is(&view1.data[i], kPanelBackground);
  EXPECT_GT(drawn, view1.width * view1.height / 3);
}

TEST(RenderFigures, ActorColorAppearsWhereTheActorProjectsAndNowhereElse) {
  Fixture fx;
  const RenderOptions o = SensorViewOptions(fx.truth);
  const std::string out = fx.tmp / "fig";
  RenderRun(fx.run, fx.seq, out, o);
  const ColorImage tracking = ReadColorPng(out + "/tracking_1.png");
  const int during = (fx.truth.onset + fx.truth.offset) / 2;
  const Camera& cam = fx.truth.camera;
  // Row 1 is the "during" frame; column 1 the first view (= the sensor's).
  const ColorImage panel = Panel(tracking, 1, 1, o);
  const Eigen::Vector3f h = fx.truth.hand_center[during];
  const Eigen::Vector2f c = cam.Project(h);
  const double radius_px = cam.fx * fx.truth.hand_radius / h.z();
  int inside = 0, inside_actor = 0, outside_actor = 0, background = 0;
  for (int v = 0; v < panel.height; ++v)
    for (int u = 0; u < panel.width; ++u) {
      const double d = std::hypot(u - c.x(), v - c.y());
      const bool actor = Is(panel.at(u, v), kActorColor);
      background += Is(panel.at(u, v), kBackgroundColor);
      if (d < 0.7 * radius_px) ++inside, inside_actor += actor;
      if (d > 1.3 * radius_px + o.point_size + 1) outside_actor += actor;
    }
  ASSERT_GT(inside, 20);
  EXPECT_GT(inside_actor, 0.8 * inside);
  EXPECT_EQ(outside_actor, 0);
  EXPECT_GT(background, panel.width * panel.height / 2);
  // Same in the overlay of that frame (labels at full opacity).
  char name[64];
  std::snprintf(name, sizeof(name), "/overlay/%06d.png", during);
  const ColorImage ov = ReadColorPng(out + name);
  inside = inside_actor = outside_actor = 0;
  for (int v = 0; v < ov.height; ++v)
    for (int u = 0; u < ov.width; ++u) {
      const double d = std::hypot(u - c.x(), v - c.y());
      const bool actor = Is(ov.at(u, v), kActorColor);
      if (d < 0.7 * radius_px) ++inside, inside_actor += actor;
      if (d > 1.3 * radius_px + o.overlay_point_size) outside_actor += actor;
    }
  EXPECT_GT(inside_actor, 0.6 * inside);  // the contact marker covers part of the hand
  EXPECT_EQ(outside_actor, 0);
  // The final segment panel shows the object in the segment color; the first panel does not.
  const ColorImage seg = ReadColorPng(out + "/segmentation_1.png");
  const Eigen::Vector2f oc = cam.Project(fx.truth.object_center0 + Eigen::Vector3f(-0.1f, 0, 0));
  const int ou = static_cast<int>(std::lround(oc.x())), ovv = static_cast<int>(std::lround(oc.y()));
  EXPECT_TRUE(Is(Panel(seg, 2, 0, o).at(ou, ovv), kSegmentColor));
  EXPECT_FALSE(Is(Panel(seg, 0, 0, o).at(ou, ovv), kSegmentColor));
}

TEST(RenderFigures, ContactMarkerIsDrawnAtTheProjectedContactPoint) {
  Fixture fx;
  RenderOptions o = SensorViewOptions(fx.truth);
  const std::string out = fx.tmp / "fig";
  RenderRun(fx.run, fx.seq, out, o);
  for (int f : {fx.truth.onset, (fx.truth.onset + fx.truth.offset) / 2, fx.truth.offset, fx.truth.offset + 3}) {
    char name[64];
    std::snprintf(name, sizeof(name), "/overlay/%06d.png", f);
    const ColorImage ov = ReadColorPng(out + name);
    double su = 0, sv = 0;
    int n = 0;
    for (int v = 0; v < ov.height; ++v)
      for (int u = 0; u < ov.width; ++u)
        if (Is(ov.at(u, v), kContactColor)) su += u, sv += v, ++n;
    if (f > fx.truth.offset) {
      EXPECT_EQ(n, 0) << "no contact after the interaction, frame " << f;
      continue;
    }
    ASSERT_GT(n, 20) << "frame " << f;
    const Eigen::Vector2f c = fx.truth.camera.Project(fx.truth.contact_point[f]);
    EXPECT_NEAR(su / n, c.x(), 1.5) << "frame " << f;
    EXPECT_NEAR(sv / n, c.y(), 1.5) << "frame " << f;
  }
}

// Centroid of the pixels of one exact color (count in n).
Eigen::Vector2d Centroid(const ColorImage& img, Rgb8 c, int* n) {
  double su = 0, sv = 0;
  *n = 0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u)
      if (Is(img.at(u, v), c)) su += u, sv += v, ++*n;
  return *n ? Eigen::Vector2d(su / *n, sv / *n) : Eigen::Vector2d(-1, -1);
}

TEST(RenderFigures, PoseFigureMarksTheContactPointBeforeAndAfterTheMotion) {
  Fixture fx;
  RenderOptions o = SensorViewOptions(fx.truth);
  // The pose figure uses view 1: from the side, so the drawer's motion towards the sensor shows.
  const Eigen::Vector3d eye(1.2, -0.3, 1.0), target(-0.15, 0.05, 1.7);
  o.look_at = {0, 0, 0, 0, 0, 1, eye.x(), eye.y(), eye.z(), target.x(), target.y(), target.z()};
  o.pose_view = 1;
  const ViewCamera side = ViewCamera::LookAt(eye, target, Eigen::Vector3d(0, -1, 0), o.width, o.height, o.fov_deg);
  const std::string out = fx.tmp / "fig";
  RenderRun(fx.run, fx.seq, out, o);
  const ColorImage pose = ReadColorPng(out + "/pose_1.png");
  // Panel 1: at the onset; panel 3: moved by the last pose, i.e. to the last contact point.
  std::vector<Eigen::Vector2d> found;
  for (const auto& [col, frame] : {std::pair<int, int>{1, fx.truth.onset}, {3, fx.truth.offset}}) {
    int n = 0;
    const Eigen::Vector2d c = Centroid(Panel(pose, col, 0, o), kContactColor, &n);
    const Eigen::Vector2d expected = side.Project(fx.truth.contact_point[frame].cast<double>());
    ASSERT_GT(n, 9) << "panel " << col;
    EXPECT_NEAR(c.x(), expected.x(), 1.0) << "panel " << col;
    EXPECT_NEAR(c.y(), expected.y(), 1.0) << "panel " << col;
    found.push_back(c);
  }
  // The drawer came 0.2 m closer: seen from the side, the marker moved by many pixels.
  EXPECT_GT((found[1] - found[0]).norm(), 10.0);
}

TEST(RenderFigures, ChosenFramesMakeOneTrackingFigure) {
  Fixture fx;
  RenderOptions o;
  o.width = 100;
  o.height = 80;
  o.gutter = 2;
  o.overlay = false;
  o.frames = {0, 3, 7, 29};
  const std::string out = fx.tmp / "fig";
  RenderRun(fx.run, fx.seq, out, o);
  const ColorImage t = ReadColorPng(out + "/tracking.png");
  EXPECT_EQ(t.width, 3 * 100 + 2 * 2);
  EXPECT_EQ(t.height, 4 * 80 + 3 * 2 + kLegendHeight);
  EXPECT_FALSE(PathExists(out + "/tracking_1.png"));
  EXPECT_FALSE(PathExists(out + "/overlay"));
}

TEST(RenderFigures, OutputFolderMustNotReplaceTheInputs) {
  Fixture fx;
  RenderOptions o;
  o.overlay = false;
  EXPECT_THROW(RenderRun(fx.run, fx.seq, fx.run, o), std::runtime_error);
  EXPECT_THROW(RenderRun(fx.run, fx.seq, fx.tmp.path(), o), std::runtime_error);
  EXPECT_THROW(RenderRun(fx.run, fx.seq, fx.seq + "/figures", o), std::runtime_error);  // inside SEQ
  EXPECT_TRUE(PathExists(fx.run + "/trajectories.npy"));
}

TEST(RenderFigures, TwoRendersOfTheSameInputAreIdentical) {
  Fixture fx;
  RenderOptions o;
  o.width = 160;
  o.height = 120;
  const RenderRunResult a = RenderRun(fx.run, fx.seq, fx.tmp / "a", o);
  const RenderRunResult b = RenderRun(fx.run, fx.seq, fx.tmp / "b", o);
  ASSERT_EQ(a.files, b.files);
  for (const std::string& f : a.files) {
    if (f.size() < 4 || f.substr(f.size() - 4) != ".png") continue;
    EXPECT_EQ(ReadColorPng(fx.tmp / ("a/" + f)).data, ReadColorPng(fx.tmp / ("b/" + f)).data) << f;
  }
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(RenderFigures, BadInputIsAClearError) {
  Fixture fx;
  RenderOptions o;
  o.overlay = false;
  const std::string out = fx.tmp / "fig";
  // Frames out of range.
  o.frames = {5, 999};
  std::string e = ErrorOf([&] { RenderRun(fx.run, fx.seq, out, o); });
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
  EXPECT_NE(e.find("999"), std::string::npos) << e;
  o.frames.clear();
  // A sequence of another length.
  TempDir other;
  SyntheticRunSpec spec;
  spec.frames = 25;
  WriteSyntheticRun(other / "run", other / "seq", spec);
  e = ErrorOf([&] { RenderRun(fx.run, other / "seq", out, o); });
  EXPECT_NE(e.find("another sequence"), std::string::npos) << e;
  // Same length, other timestamps.
  {
    const std::string result = fx.run + "/result.json";
    std::filesystem::copy_file(result, result + ".keep");
    Json j = ReadJsonFile(result);
    j["sequence"]["timestamps"][3] = j["sequence"]["timestamps"][3].get<double>() + 0.5;
    WriteJsonFile(result, j);
    e = ErrorOf([&] { RenderRun(fx.run, fx.seq, out, o); });
    EXPECT_NE(e.find("another sequence"), std::string::npos) << e;
    EXPECT_NE(e.find("frame 3"), std::string::npos) << e;
    std::filesystem::remove(result);
    // The pipeline's full-sequence length, when given, must match too.
    j = ReadJsonFile(result + ".keep");
    j["sequence"]["sequence_frames"] = 99;
    WriteJsonFile(result, j);
    e = ErrorOf([&] { RenderRun(fx.run, fx.seq, out, o); });
    EXPECT_NE(e.find("another sequence"), std::string::npos) << e;
    std::filesystem::remove(result);
    std::filesystem::rename(result + ".keep", result);
  }
  // A contact entry at a time the run did not track.
  {
    const std::string contact = fx.run + "/contact_1.txt";
    std::filesystem::copy_file(contact, contact + ".keep");
    std::vector<StampedPose> c = ReadTumTrajectory(contact);
    c.back().timestamp = 5000.0;
    WriteTumTrajectory(contact, c);
    e = ErrorOf([&] { RenderRun(fx.run, fx.seq, out, o); });
    EXPECT_NE(e.find("contact_1.txt"), std::string::npos) << e;
    EXPECT_NE(e.find("no tracked frame"), std::string::npos) << e;
    std::filesystem::rename(contact + ".keep", contact);
  }
  // Missing files, one at a time.
  for (const char* name : {"trajectories.npy", "labels.npy", "model.ply", "contact_1.txt", "object_1_poses.txt", "result.json"}) {
    const std::string path = fx.run + "/" + name, keep = path + ".keep";
    std::filesystem::rename(path, keep);
    e = ErrorOf([&] { RenderRun(fx.run, fx.seq, out, o); });
    EXPECT_NE(e.find(name), std::string::npos) << name << ": " << e;
    std::filesystem::rename(keep, path);
  }
  EXPECT_FALSE(PathExists(out)) << "a failed render leaves no output folder";
  // The optional cluster: absent is a note, not an error.
  std::filesystem::remove(fx.run + "/object_1_cluster.npy");
  const RenderRunResult r = RenderRun(fx.run, fx.seq, out, o);
  ASSERT_EQ(r.notes.size() >= 1, true);
  bool noted = false;
  for (const std::string& n : r.notes) noted |= n.find("object_1_cluster.npy absent") != std::string::npos;
  EXPECT_TRUE(noted);
  EXPECT_TRUE(PathExists(out + "/segmentation_1.png"));
  // A bad option names its key.
  o.width = 0;
  e = ErrorOf([&] { RenderRun(fx.run, fx.seq, out, o); });
  EXPECT_NE(e.find("render.width"), std::string::npos) << e;
}

TEST(RenderFigures, CommandLineReportsAMissingRunFile) {
  Fixture fx;
  std::filesystem::remove(fx.run + "/labels.npy");
  const std::string cmd = std::string(CMX_BINARY) + " render " + fx.run + " --seq " + fx.seq + " --out " + (fx.tmp / "fig") + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string text;
  std::array<char, 4096> buffer;
  while (size_t n = fread(buffer.data(), 1, buffer.size(), pipe)) text.append(buffer.data(), n);
  const int status = pclose(pipe);
  EXPECT_NE(WEXITSTATUS(status), 0);
  EXPECT_NE(text.find("labels.npy"), std::string::npos) << text;
}

}  // namespace
}  // namespace cmx
