// Non-rigid ICP (paper §3.2) on small analytic scenes built here.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <random>

#include "core/options.h"
#include "registration/correspondence.h"
#include "registration/nonrigid_icp.h"
#include "registration/rigid_icp.h"
#include "tests/registration_test_scene.h"

namespace cmx {
namespace {

using testscene::Median;
using testscene::Percentile;

// CMX_TEST_VERBOSE=1 prints every Gauss-Newton step.
NonRigidCallback Trace() {
  if (!std::getenv("CMX_TEST_VERBOSE")) return {};
  return [](const NonRigidIteration& it) {
    std::printf("  icp %2d gn %2d E %.6e -> %.6e %s lm %.1e pairs %5d cg %4d rel %.2e step %.3e\n", it.icp_iteration,
                it.gauss_newton_iteration, it.energy, it.energy_after, it.accepted ? "ok " : "REJ", it.lm_lambda,
                it.correspondences, it.cg_iterations, it.cg_relative_residual, it.max_step);
  };
}

// CMX_TEST_SET="key=value,key=value" overrides nonrigid options (for experiments).
NonRigidIcpOptions Env(NonRigidIcpOptions o = {}) {
  const char* e = std::getenv("CMX_TEST_SET");
  if (!e) return o;
  OptionSet set;
  set.Add("nonrigid", &o);
  std::string all(e);
  size_t start = 0;
  while (start < all.size()) {
    size_t end = all.find(',', start);
    if (end == std::string::npos) end = all.size();
    set.Set("nonrigid." + all.substr(start, end - start));
    start = end + 1;
  }
  return o;
}

double RotationErrorDeg(const Eigen::Matrix3f& a, const Eigen::Matrix3d& b) {
  const Eigen::AngleAxisd aa(a.cast<double>().transpose() * b);
  return std::abs(aa.angle()) * 180.0 / M_PI;
}

TEST(NonRigidIcp, RigidMotionRecoveredByEveryPoint) {
  const Camera cam = testscene::SmallCamera();
  const Eigen::Isometry3d T = testscene::TurnAndShift();
  const auto model = testscene::RenderBumps(cam, 3, 24);
  // The frame at full Kinect resolution (3.8 mm spacing at 2 m).
  const auto frame = testscene::RenderBumps(Camera{}, 1, 0, T);
  ASSERT_GT(model.cloud.size(), 3000u);
  // One frame with up to 4 cm of motion from identity: a wider gate and more iterations than
  // the tracking defaults (which expect one frame's motion).
  NonRigidIcpOptions o;
  o.max_distance = 0.08;
  o.max_icp_iterations = 15;
  o.max_cg_iterations = 20;
  const NonRigidIcpResult r = RegisterNonRigid(model.cloud, frame.cloud, Env(o), Trace());
  double worst_pos = 0, worst_rot = 0, worst_off = 0;
  std::vector<double> errs;
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    const Eigen::Vector3d x = model.cloud.points[i].cast<double>();
    errs.push_back(1e3 * (r.warped_points[i].cast<double>() - T * x).norm());
    worst_pos = std::max(worst_pos, (r.warped_points[i].cast<double>() - T * x).norm());
    worst_rot = std::max(worst_rot, RotationErrorDeg(r.transforms[i].linear(), T.linear()));
    // The transform itself, not just its point: it must also carry a point 5 cm away.
    const Eigen::Vector3d off = x + Eigen::Vector3d(0.05, 0, 0);
    worst_off = std::max(worst_off, (r.transforms[i].cast<double>() * off - T * off).norm());
  }
  if (std::getenv("CMX_TEST_VERBOSE")) {
    NonRigidIcp icp(model.cloud, Env(o));
    const auto& g = icp.graph();
    int shown = 0;
    for (size_t i = 0; i < model.cloud.size() && shown < 8; ++i) {
      const double err = (r.warped_points[i].cast<double>() - T * model.cloud.points[i].cast<double>()).norm();
      if (err < 5e-3) continue;
      ++shown;
      std::printf("point %zu id %d px (%d,%d) err %.1f mm corr %d deg %d params %.4f %.4f %.4f %.4f %.4f %.4f\n", i, model.ids[i],
                  model.cloud.pixels[i].x(), model.cloud.pixels[i].y(), 1e3 * err, r.correspondence[i],
                  g.offsets[i + 1] - g.offsets[i], r.parameters[i][0], r.parameters[i][1], r.parameters[i][2], r.parameters[i][3], r.parameters[i][4], r.parameters[i][5]);
    }
    std::printf("edges %zu\n", g.edges());
  }
  std::printf("rigid motion: median point %.4f mm\n", Median(errs));
  std::printf("rigid motion: worst point %.4f mm, worst rotation %.4f deg, worst 5 cm off %.4f mm; %d GN\n",
              1e3 * worst_pos, worst_rot, 1e3 * worst_off, r.gauss_newton_iterations);
  EXPECT_LT(worst_pos, 0.5e-3);
  EXPECT_LT(worst_rot, 0.1);
  EXPECT_LT(worst_off, 0.5e-3 + 0.05 * 0.1 * M_PI / 180.0);
  EXPECT_GT(r.correspondences, static_cast<int>(model.cloud.size() * 0.9));
}

struct DoorErrors {
  double door_median_mm, door_p90_mm, wall_median_mm, wall_max_mm;
};

DoorErrors DoorErrorsOf(const testscene::Rendered& model, const std::vector<Eigen::Vector3f>& warped, double angle) {
  std::vector<double> door, wall;
  const Eigen::Isometry3d T = testscene::DoorMotion(angle);
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    const Eigen::Vector3d p = model.cloud.points[i].cast<double>();
    if (model.ids[i] == testscene::kDoor) door.push_back(1e3 * (warped[i].cast<double>() - T * p).norm());
    if (model.ids[i] == testscene::kWall) wall.push_back(1e3 * (warped[i].cast<double>() - p).norm());
  }
  return {Median(door), Percentile(door, 0.9), Median(wall), Percentile(wall, 1.0)};
}

TEST(NonRigidIcp, DoorOpeningTenDegreesKeepsTheHingeDiscontinuity) {
  const Camera cam = testscene::SmallCamera();
  const double angle = 10.0 * M_PI / 180.0;
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  const auto frame = testscene::Render(testscene::DoorScene(angle), cam, 1);
  ASSERT_GT(model.cloud.size(), 4000u);
  NonRigidIcpOptions o;
  // One frame with the whole 10 degree swing: the far edge moves 10 cm.
  o.max_distance = 0.12;
  // The paper's graph. With the default crease cut the panel is freed from the floor it
  // stands on, and its in-plane position is then observed only at its edges: after one 10
  // degree step it sits 7.9 mm towards the hinge, slid within its own plane.
  // Frame by frame the default graph keeps it within 2 mm (Tracker.DoorOpeningTrackedFrameByFrame).
  o.concave_crease_deg = 0;
  o.max_icp_iterations = 30;
  o.max_cg_iterations = 20;
  const NonRigidIcpResult r = RegisterNonRigid(model.cloud, frame.cloud, Env(o), Trace());
  const DoorErrors e = DoorErrorsOf(model, r.warped_points, angle);
  RecordProperty("door_median_mm", std::to_string(e.door_median_mm));
  std::printf("non-rigid: door median %.3f mm, p90 %.3f mm; wall median %.3f mm, max %.3f mm; %d GN, %d CG\n",
              e.door_median_mm, e.door_p90_mm, e.wall_median_mm, e.wall_max_mm, r.gauss_newton_iterations,
              r.cg_iterations);
  std::printf("time: index %.1f ms, corr %.1f ms, assembly %.1f ms, coarse %.1f ms, cg %.1f ms, total %.1f ms\n",
              1e3 * r.seconds_index, 1e3 * r.seconds_correspondences, 1e3 * r.seconds_assembly, 1e3 * r.seconds_coarse,
              1e3 * r.seconds_cg, 1e3 * r.seconds_total);
  EXPECT_LT(e.door_median_mm, 2.0);
  EXPECT_LT(e.wall_median_mm, 1.0);

  RigidIcpOptions ro;
  ro.max_distance = o.max_distance;
  const RigidIcpResult rr = RegisterRigidIcp(model.cloud, frame.cloud, ro);
  std::vector<Eigen::Vector3f> rigid(model.cloud.size());
  for (size_t i = 0; i < rigid.size(); ++i) rigid[i] = (rr.T_target_source * model.cloud.points[i].cast<double>()).cast<float>();
  const DoorErrors er = DoorErrorsOf(model, rigid, angle);
  std::printf("rigid: door median %.3f mm; wall median %.3f mm\n", er.door_median_mm, er.wall_median_mm);
  EXPECT_GT(er.door_median_mm, 5.0 * e.door_median_mm);
  EXPECT_GT(er.door_median_mm, 10.0);
}

// Kinect-like noise on model and frame: depth along the ray (sigma 3 mm) and normals
// (sigma about 8 degrees), seeded.
testscene::Rendered Noisy(testscene::Rendered r, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> depth(0.0f, 0.003f), tilt(0.0f, 0.14f);
  for (size_t i = 0; i < r.cloud.size(); ++i) {
    Eigen::Vector3f& p = r.cloud.points[i];
    p *= 1.0f + depth(rng) / p.z();
    Eigen::Vector3f& n = r.cloud.normals[i];
    n = (n + Eigen::Vector3f(tilt(rng), tilt(rng), tilt(rng))).normalized();
  }
  return r;
}

// On noisy depth some point always moves more than convergence_threshold in a step (its pair
// flips between noisy neighbours), so only the energy test can say the step changed nothing;
// and points that few graph edges constrain must not take the large turns the zero-angle
// linearization gets wrong, which raise E and get the whole step undone.
TEST(NonRigidIcp, NoisyDepthConvergesWithinTheRotationTrustRegion) {
  const Camera cam = testscene::SmallCamera();
  const double angle = 1.5 * M_PI / 180.0;
  const auto model = Noisy(testscene::Render(testscene::DoorScene(0.0), cam, 4), 1);
  const auto frame = Noisy(testscene::Render(testscene::DoorScene(angle), cam, 1), 2);
  struct Run {
    NonRigidIcpResult r;
    int rejected = 0;
    double max_turn_deg = 0;
  };
  const NonRigidCallback trace = Trace();
  auto run = [&](NonRigidIcpOptions o) {
    o.max_icp_iterations = 20;
    Run out;
    out.r = RegisterNonRigid(model.cloud, frame.cloud, Env(o), [&](const NonRigidIteration& it) {
      if (!it.accepted) ++out.rejected;
      out.max_turn_deg = std::max(out.max_turn_deg, it.max_step_rotation_deg);
      if (trace) trace(it);
    });
    return out;
  };
  const Run now = run({});
  NonRigidIcpOptions old;
  old.convergence_energy_ratio = 0;
  old.max_step_rotation_deg = 0;
  const Run before = run(old);
  const DoorErrors e_now = DoorErrorsOf(model, now.r.warped_points, angle);
  const DoorErrors e_before = DoorErrorsOf(model, before.r.warped_points, angle);
  std::printf("defaults: %d ICP, converged %d, %d rejected, largest turn %.2f deg, door median %.2f mm, wall %.2f mm\n",
              now.r.icp_iterations, now.r.converged, now.rejected, now.max_turn_deg, e_now.door_median_mm, e_now.wall_median_mm);
  std::printf("no energy test, no trust region: %d ICP, converged %d, %d rejected, largest turn %.2f deg, door median %.2f mm, wall %.2f mm\n",
              before.r.icp_iterations, before.r.converged, before.rejected, before.max_turn_deg, e_before.door_median_mm,
              e_before.wall_median_mm);
  // The scene has the trouble: the old solver runs to the cap, undoing steps that turn points by tens of degrees.
  EXPECT_FALSE(before.r.converged);
  EXPECT_GE(before.rejected, 3);
  EXPECT_GT(before.max_turn_deg, 30.0);
  // Now: converged well before the cap, no turn beyond the trust region, no step undone more
  // than once, and nothing lost by stopping.
  EXPECT_TRUE(now.r.converged);
  EXPECT_LE(now.r.icp_iterations, 12);
  EXPECT_LE(now.rejected, 1);
  EXPECT_LE(now.max_turn_deg, 5.0 + 1e-9);
  EXPECT_LT(e_now.door_median_mm, 2.0);
  EXPECT_LT(e_now.wall_median_mm, 1.0);
  EXPECT_LT(e_now.door_median_mm, e_before.door_median_mm + 0.1);
}

TEST(StiffnessGraph, ConcaveCreasesAreCutConvexOnesKept) {
  // A box on the floor (camera frame, y down): floor y = 0.7, box front z = 1.6, box top
  // y = 0.4. Floor-front meet in a concave crease, front-top in a convex one.
  std::vector<Eigen::Vector3f> points, normals;
  std::vector<int> part;  // 0 floor, 1 front, 2 top
  for (int a = 0; a < 20; ++a) {
    for (int b = 0; b < 20; ++b) {
      const float x = 0.05f + 0.015f * a, t = 0.015f * b;
      points.emplace_back(x, 0.7f, 1.6f - 0.3f + t);  // floor in front of the box
      normals.emplace_back(0, -1, 0);
      part.push_back(0);
      points.emplace_back(x, 0.4f + t, 1.6f);  // front face
      normals.emplace_back(0, 0, -1);
      part.push_back(1);
      points.emplace_back(x, 0.4f, 1.6f + t);  // top face
      normals.emplace_back(0, -1, 0);
      part.push_back(2);
    }
  }
  auto edges_between = [&](const StiffnessGraph& g, int p, int q) {
    int count = 0;
    for (size_t e = 0; e < g.edges(); ++e) {
      const int a = part[g.edge_i[e]], b = part[g.edge_j[e]];
      count += (a == p && b == q) || (a == q && b == p);
    }
    return count;
  };
  NonRigidIcpOptions o;
  o.neighbours = 8;
  const StiffnessGraph cut = BuildStiffnessGraph(points, o, &normals);
  const StiffnessGraph kept = BuildStiffnessGraph(points, o);  // no normals: the paper's graph
  o.concave_crease_deg = 0;
  const StiffnessGraph off = BuildStiffnessGraph(points, o, &normals);
  EXPECT_GT(edges_between(kept, 0, 1), 0);
  EXPECT_EQ(edges_between(off, 0, 1), edges_between(kept, 0, 1));
  EXPECT_EQ(edges_between(cut, 0, 1), 0);                           // concave: cut
  EXPECT_EQ(edges_between(cut, 1, 2), edges_between(kept, 1, 2));  // convex: kept
  EXPECT_GT(edges_between(cut, 1, 2), 0);
  EXPECT_EQ(edges_between(cut, 0, 0), edges_between(kept, 0, 0));  // flat: kept
  std::vector<Eigen::Vector3f> too_few(3, Eigen::Vector3f::UnitZ());
  EXPECT_THROW(BuildStiffnessGraph(points, o, &too_few), std::invalid_argument);
}

TEST(NonRigidIcp, TornEdgesLeaveTheStiffnessTerm) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  NonRigidIcp icp(model.cloud, Env());
  const size_t E = icp.graph().edges();
  const std::vector<double> weights = icp.graph().weight;
  // Move one point: the energy on fixed (identity) correspondences includes its edges...
  std::vector<int> corr(model.cloud.size());
  for (size_t i = 0; i < corr.size(); ++i) corr[i] = static_cast<int>(i);
  std::vector<Vector6d> params(model.cloud.size(), Vector6d::Zero());
  const int moved = 0;
  params[moved][4] = 0.01;
  const double before = icp.Energy(model.cloud, model.cloud, corr, params);
  // ...until they are torn: then only its data term is left.
  std::vector<char> torn(E, 0);
  int torn_count = 0;
  for (size_t e = 0; e < E; ++e) {
    if (icp.graph().edge_i[e] == moved || icp.graph().edge_j[e] == moved) torn[e] = 1, ++torn_count;
  }
  ASSERT_GT(torn_count, 0);
  icp.TearEdges(torn);
  const double after = icp.Energy(model.cloud, model.cloud, corr, params);
  EXPECT_LT(after, before);
  for (size_t e = 0; e < E; ++e) EXPECT_EQ(icp.graph().weight[e], torn[e] ? 0.0 : weights[e]);
  // Restored when no longer flagged.
  icp.TearEdges(std::vector<char>(E, 0));
  EXPECT_EQ(icp.graph().weight, weights);
  EXPECT_DOUBLE_EQ(icp.Energy(model.cloud, model.cloud, corr, params), before);
  EXPECT_THROW(icp.TearEdges(std::vector<char>(E + 1, 0)), std::invalid_argument);
}

TEST(NonRigidIcp, ConvergedInputStaysPut) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  const auto frame = testscene::Render(testscene::DoorScene(0.0), cam, 1);
  const NonRigidIcpResult r = RegisterNonRigid(model.cloud, frame.cloud);
  double worst = 0;
  for (size_t i = 0; i < model.cloud.size(); ++i) worst = std::max(worst, (r.warped_points[i] - model.cloud.points[i]).cast<double>().norm());
  EXPECT_LT(worst, 1e-4);
  EXPECT_TRUE(r.converged);
  EXPECT_LE(r.gauss_newton_iterations, 2);
  ASSERT_GE(r.energy.size(), 2u);
  EXPECT_LE(r.energy.back(), r.energy.front() * (1 + 1e-9) + 1e-12);
}

// A wall, and in the frame a same-coloured panel 2.5 cm in front of part of it (a hand over a
// handle): the covered wall points must not pair with the panel when the camera is known.
TEST(NonRigidIcp, OccludedPointsGetNoCorrespondence) {
  const Camera cam = testscene::SmallCamera();
  const Eigen::Vector3f grey(0.5f, 0.5f, 0.5f);
  const testscene::Rect wall{{-1.5, -1.2, 2.0}, {3.0, 0, 0}, {0, 2.4, 0}, grey, 1};
  const testscene::Rect panel{{-0.2, -0.2, 1.975}, {0.4, 0, 0}, {0, 0.4, 0}, grey, 2};
  const auto model = testscene::Render({wall}, cam, 4);
  const auto frame = testscene::Render({wall, panel}, cam, 2);
  auto covered = [&](const Eigen::Vector3f& p) {  // the panel is in front of this wall point
    const Eigen::Vector3f q = p * (1.975f / p.z());
    return std::abs(q.x()) < 0.2f && std::abs(q.y()) < 0.2f;
  };
  NonRigidIcpOptions o;
  o.max_icp_iterations = 1;
  int n_covered = 0, paired_blind = 0, paired_seeing = 0, open_unpaired = 0;
  NonRigidIcp blind(model.cloud, o), seeing(model.cloud, o);
  seeing.SetCamera(cam, 2);
  const NonRigidIcpResult rb = blind.Register(model.cloud, frame.cloud);
  const NonRigidIcpResult rs = seeing.Register(model.cloud, frame.cloud);
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    if (covered(model.cloud.points[i])) {
      ++n_covered;
      paired_blind += rb.correspondence[i] >= 0;
      paired_seeing += rs.correspondence[i] >= 0;
    } else {
      open_unpaired += rs.correspondence[i] < 0;
    }
  }
  std::printf("%d covered points: %d paired without the camera, %d with; %d open points unpaired\n", n_covered,
              paired_blind, paired_seeing, open_unpaired);
  ASSERT_GT(n_covered, 100);
  EXPECT_GT(paired_blind, n_covered * 9 / 10);  // without visibility they pair with the panel
  EXPECT_EQ(paired_seeing, 0);
  EXPECT_LT(open_unpaired, static_cast<int>(model.cloud.size()) / 50);  // and the rest still pairs
  // The wall stays put with the camera; without it, the covered part is pulled towards the panel.
  double worst_seeing = 0;
  for (size_t i = 0; i < model.cloud.size(); ++i)
    worst_seeing = std::max(worst_seeing, static_cast<double>((rs.warped_points[i] - model.cloud.points[i]).norm()));
  EXPECT_LT(worst_seeing, 1e-3);
}

// Each model point's nearest frame point has a normal 90 degrees off (an edge), its partner on
// the same surface is 12 mm away: the pair is the closest compatible candidate, not nothing.
TEST(NonRigidIcp, PairsWithTheClosestCompatibleCandidate) {
  auto grid = [](float dz, const Eigen::Vector3f& normal) {
    PointCloud c;
    for (int y = 0; y < 30; ++y)
      for (int x = 0; x < 30; ++x) {
        c.points.emplace_back(0.01f * x, 0.01f * y, 2.0f + dz);
        c.normals.push_back(normal);
        c.colors.emplace_back(0.5f, 0.5f, 0.5f);
      }
    return c;
  };
  const PointCloud model = grid(0.f, {0, 0, -1});
  PointCloud frame = grid(-0.012f, {0, 0, -1});
  const PointCloud edge = grid(-0.005f, {1, 0, 0});
  for (size_t i = 0; i < edge.size(); ++i) frame.push_back_from(edge, i);
  NonRigidIcpOptions o;
  o.max_icp_iterations = 1;
  o.correspondence_candidates = 1;
  const NonRigidIcpResult nearest_only = RegisterNonRigid(model, frame, o);
  o.correspondence_candidates = 8;
  const NonRigidIcpResult candidates = RegisterNonRigid(model, frame, o);
  int paired = 0;
  for (size_t i = 0; i < model.size(); ++i) paired += candidates.correspondence[i] >= 0 && candidates.correspondence[i] < 900;
  std::printf("pairs: nearest only %d, closest compatible of 8: %d (of %zu)\n", nearest_only.correspondences,
              candidates.correspondences, model.size());
  EXPECT_EQ(nearest_only.correspondences, 0);
  EXPECT_EQ(paired, static_cast<int>(model.size()));  // all on the surface, none on the edge
}

// A surface 40 % darker in the frame (turned away from the light) still pairs in chromaticity but
// not in RGB; a surface of another hue (skin against a grey handle) pairs in neither.
TEST(NonRigidIcp, ChromaticityIgnoresShadingButNotHue) {
  auto plane = [](const Eigen::Vector3f& color) {
    PointCloud c;
    for (int y = 0; y < 20; ++y)
      for (int x = 0; x < 20; ++x) {
        c.points.emplace_back(0.01f * x, 0.01f * y, 2.0f);
        c.normals.emplace_back(0.f, 0.f, -1.f);
        c.colors.push_back(color);
      }
    return c;
  };
  const Eigen::Vector3f wood(0.56f, 0.35f, 0.20f), skin(0.88f, 0.66f, 0.53f), grey(0.70f, 0.70f, 0.74f);
  auto pairs = [&](const std::string& space, double limit, const Eigen::Vector3f& model_color,
                   const Eigen::Vector3f& frame_color) {
    NonRigidIcpOptions o;
    o.max_icp_iterations = 1;
    o.color_space = space;
    o.max_color_difference = limit;
    return RegisterNonRigid(plane(model_color), plane(frame_color), o).correspondences;
  };
  EXPECT_EQ(pairs("chromaticity", 0.05, wood, 0.6f * wood), 400);
  EXPECT_EQ(pairs("rgb", 0.25, wood, 0.6f * wood), 0);
  EXPECT_EQ(pairs("chromaticity", 0.05, grey, skin), 0);
  EXPECT_EQ(pairs("chromaticity", 0.05, grey, 0.7f * skin), 0);
}

// Wood grain: dark and light stripes of one hue (same chromaticity). A striped plane slid 5 mm
// along itself: chromaticity pairs dark points with light ones and nothing pulls the plane along
// (point-to-plane sees no motion); with the brightness test dark pairs only with dark, and the
// stripes' edges pull. Only partly: points inside a stripe still pair with their unmoved
// nearest neighbour, whose point-to-point pull holds the plane back (the sliding the tracker
// suffers on every surface that moves along itself, docs/nonrigid.md).
TEST(NonRigidIcp, PointsWithoutCorrespondencesFollowTheirNeighbours) {
  const Camera cam = testscene::SmallCamera();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(1.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d centre(0, 0, 2.0);
  T.translation() = centre - T.linear() * centre + Eigen::Vector3d(0.01, 0.005, -0.01);
  const auto model = testscene::RenderBumps(cam, 3, 24);
  auto frame = testscene::RenderBumps(cam, 1, 0, T);
  // Cut a 20 cm hole into the moved surface: the model points there see nothing.
  PointCloud holed;
  for (size_t i = 0; i < frame.cloud.size(); ++i) {
    const Eigen::Vector3d p0 = T.inverse() * frame.cloud.points[i].cast<double>();
    if (std::abs(p0.x() + 0.2) < 0.1 && std::abs(p0.y() + 0.1) < 0.1) continue;
    holed.push_back_from(frame.cloud, i);
  }
  const NonRigidIcpResult r = RegisterNonRigid(model.cloud, holed, Env(), Trace());
  NonRigidIcp icp(model.cloud, {});
  const StiffnessGraph& g = icp.graph();
  // Each orphan against (a) the truth and (b) where its matched graph neighbours' transforms
  // carry it: following the neighbours means agreeing with (b) closely; the truth differs by
  // what the neighbours themselves get wrong (nearest neighbours at the hole's rim on a curved
  // surface pull them about a millimetre).
  std::vector<double> orphan_truth, orphan_follow, motion;
  for (size_t i = 0; i < model.cloud.size(); ++i) {
    if (r.correspondence[i] >= 0) continue;
    const Eigen::Vector3d x = model.cloud.points[i].cast<double>();
    orphan_truth.push_back(1e3 * (r.warped_points[i].cast<double>() - T * x).norm());
    motion.push_back(1e3 * (T * x - x).norm());
    for (int a = g.offsets[i]; a < g.offsets[i + 1]; ++a) {
      const int j = g.adjacent[a];
      if (r.correspondence[j] < 0) continue;
      orphan_follow.push_back(1e3 * (r.warped_points[i] - r.transforms[j] * model.cloud.points[i]).cast<double>().norm());
    }
  }
  std::printf("%zu points without correspondence (moved %.1f mm): error %.3f mm median; %zu neighbour predictions, "
              "median %.3f mm, max %.3f mm off\n", orphan_truth.size(), Median(motion), Median(orphan_truth),
              orphan_follow.size(), Median(orphan_follow), Percentile(orphan_follow, 1.0));
  ASSERT_GT(orphan_truth.size(), 20u);
  ASSERT_GT(orphan_follow.size(), 20u);
  EXPECT_GT(Median(motion), 10.0);
  EXPECT_LT(Median(orphan_truth), 2.0);
  EXPECT_LT(Median(orphan_follow), 0.3);
  EXPECT_LT(Percentile(orphan_follow, 1.0), 1.0);
}

// The door turned 3 degrees, registered from its frame-0 model (every model_stride-th pixel)
// once per thread count; with `camera` the camera is set (visibility test on the pixel grid).
std::vector<NonRigidIcpResult> RegisterDoorOnThreads(int model_stride, const std::vector<int>& threads, bool camera) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, model_stride);
  const auto frame = testscene::Render(testscene::DoorScene(3.0 * M_PI / 180.0), cam, 1);
  NonRigidIcpOptions o;
  o.max_icp_iterations = 4;
  const int saved = omp_get_max_threads();
  std::vector<NonRigidIcpResult> runs;
  for (int t : threads) {
    omp_set_num_threads(t);
    NonRigidIcp icp(model.cloud, o);
    if (camera) icp.SetCamera(cam, 1);
    runs.push_back(icp.Register(model.cloud, frame.cloud));
  }
  omp_set_num_threads(saved);
  return runs;
}

TEST(NonRigidIcp, SameResultOnAnyThreadCount) {
  const std::vector<NonRigidIcpResult> runs = RegisterDoorOnThreads(6, {1, 2}, false);
  const NonRigidIcpResult &a = runs[0], &b = runs[1];
  ASSERT_EQ(a.gauss_newton_iterations, b.gauss_newton_iterations);
  ASSERT_EQ(a.cg_iterations, b.cg_iterations);
  for (size_t i = 0; i < a.warped_points.size(); ++i) ASSERT_EQ(a.warped_points[i], b.warped_points[i]) << i;
  EXPECT_EQ(a.energy, b.energy);
}

// With the camera set: the frame's pixel grid (visibility test), filled by
// each thread in its own band of rows, and the CG in one parallel region whose threads each
// add the partial sums: 1, 2 and 3 threads (an odd split of the rows) give the same bits.
// Model rows every 3rd pixel: some fall on the 3-thread split's band edges (rows 79-80, 159-160).
TEST(NonRigidIcp, SameResultOnAnyThreadCountWithTheCameraSet) {
  const std::vector<NonRigidIcpResult> runs = RegisterDoorOnThreads(3, {1, 2, 3}, true);
  ASSERT_GT(runs[0].cg_iterations, 0);
  for (size_t k = 1; k < runs.size(); ++k) {
    const NonRigidIcpResult &a = runs[0], &b = runs[k];
    ASSERT_EQ(a.cg_iterations, b.cg_iterations) << k;
    EXPECT_EQ(a.cg_relative_residual, b.cg_relative_residual) << k;
    EXPECT_EQ(a.correspondence, b.correspondence) << k;
    EXPECT_EQ(a.energy, b.energy) << k;
    for (size_t i = 0; i < a.warped_points.size(); ++i) ASSERT_EQ(a.warped_points[i], b.warped_points[i]) << k << " " << i;
  }
}

TEST(NonRigidIcp, ReportsDiagnosticsAndCallsBack) {
  const Camera cam = testscene::SmallCamera();
  const auto model = testscene::Render(testscene::DoorScene(0.0), cam, 4);
  const auto frame = testscene::Render(testscene::DoorScene(2.0 * M_PI / 180.0), cam, 1);
  int calls = 0;
  const NonRigidIcpResult r = RegisterNonRigid(model.cloud, frame.cloud, {}, [&](const NonRigidIteration& it) {
    EXPECT_EQ(it.gauss_newton_iteration, calls);
    EXPECT_GT(it.correspondences, 0);
    EXPECT_GT(it.cg_iterations, 0);
    EXPECT_TRUE(std::isfinite(it.energy));
    ++calls;
  });
  EXPECT_EQ(calls, r.gauss_newton_iterations);
  EXPECT_EQ(r.energy.size(), static_cast<size_t>(calls) + 1);
  EXPECT_LT(r.energy.back(), r.energy.front());
  EXPECT_GT(r.seconds_total, 0);
  EXPECT_EQ(r.warped_points.size(), model.cloud.size());
  EXPECT_EQ(r.transforms.size(), model.cloud.size());
}

PointCloud Cloud(const std::vector<Eigen::Vector3f>& pts) {
  PointCloud c;
  for (const auto& p : pts) {
    c.points.push_back(p);
    c.normals.push_back(Eigen::Vector3f(0, 0, -1));
    c.colors.push_back(Eigen::Vector3f(0.5f, 0.5f, 0.5f));
    c.pixels.emplace_back(0, 0);
  }
  return c;
}

template <class F>
void ExpectInvalid(F&& f, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning \"" << fragment << "\"";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(NonRigidIcp, DegenerateInputGetsAClearError) {
  const Camera cam = testscene::SmallCamera();
  const PointCloud good = testscene::Render(testscene::DoorScene(0.0), cam, 8).cloud;
  const PointCloud empty;
  ExpectInvalid([&] { RegisterNonRigid(empty, good); }, "empty");
  ExpectInvalid([&] { RegisterNonRigid(good, empty); }, "frame is empty");
  ExpectInvalid([&] { RegisterNonRigid(Cloud({{0, 0, 1}}), good); }, "1 point");
  std::vector<Eigen::Vector3f> line;
  for (int i = 0; i < 50; ++i) line.emplace_back(0.01f * i, 0.02f * i, 1.0f);
  ExpectInvalid([&] { RegisterNonRigid(Cloud(line), good); }, "collinear");
  ExpectInvalid([&] { RegisterNonRigid(good, Cloud(line)); }, "collinear");
  PointCloud nan = good;
  nan.points[7].x() = std::numeric_limits<float>::quiet_NaN();
  ExpectInvalid([&] { RegisterNonRigid(nan, good); }, "not finite");
  ExpectInvalid([&] { RegisterNonRigid(good, nan); }, "not finite");
  PointCloud no_normals = good;
  no_normals.normals.clear();
  ExpectInvalid([&] { RegisterNonRigid(no_normals, good); }, "normals");
  NonRigidIcp icp(good, {});
  const PointCloud other = testscene::Render(testscene::DoorScene(0.0), cam, 4).cloud;
  ExpectInvalid([&] { icp.Register(other, good); }, "model has");
  NonRigidIcpOptions bad;
  bad.huber_delta = 0;
  ExpectInvalid([&] { RegisterNonRigid(good, good, bad); }, "nonrigid.huber_delta");
  bad = {};
  bad.neighbours = 0;
  ExpectInvalid([&] { RegisterNonRigid(good, good, bad); }, "nonrigid.neighbours");
}

TEST(NonRigidIcp, WarpParametersRoundTrip) {
  Vector6d p;
  p << 0.1, -0.2, 0.3, 0.01, 0.02, -0.03;
  const Eigen::Vector3d c(0.2, -0.1, 2.0);
  const Eigen::Isometry3d T = WarpParamsToIsometry(p, c);
  EXPECT_LT((IsometryToWarpParams(T, c) - p).norm(), 1e-12);
  const Eigen::Vector3d x(0.5, 0.4, 1.7);
  EXPECT_LT((T * x - (EulerToRotation(p[0], p[1], p[2]) * (x - c) + c + p.tail<3>())).norm(), 1e-12);
}

}  // namespace
}  // namespace cmx
