#include "pipeline.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/run_folder.h"
#include "core/threads.h"
#include "core/trajectory_io.h"

namespace cmx {

void RunOptions::Check() const {
  CheckThreadCount("threads", threads, 0);
  CheckNonNegative("first_frame", first_frame);
  CheckRange("frame_memory_mb", frame_memory_mb, 0, 1 << 20);
  if (end_frame != -1 && end_frame <= first_frame)
    throw std::invalid_argument("end_frame must be -1 or > first_frame (" + std::to_string(first_frame) + ", got " +
                                std::to_string(end_frame) + ")");
}

PipelineOptions::PipelineOptions() {
  // The model is fixed in its point set and every point carries a 6DOF warp: keep it at ~1 cm
  // spacing. Frames are only searched for correspondences: denser is cheap.
  model.pixel_stride = 2;
  model.voxel_size = 0.01;
  frames.pixel_stride = 2;
  // Noisy sensor depth is smoothed before the tracking sees it (3 px at 640x480, 1 at 320x240):
  // on Kinect noise the raw depth's normals scatter by some 20 deg and the hand is lost.
  model.depth_filter_radius = 0.005;
  frames.depth_filter_radius = 0.005;
}

// The roles of the keys (core/options.h): the paper's parameters, and the limits and internals
// that `cmx run --help` leaves to `cmx options`.
void BindOptions(OptionSet& set, PipelineOptions& o) {
  const std::vector<std::string> normals_limits = {"normals", "normal_radius_px", "max_depth_jump", "knn", "depth_filter_min_noise"};
  set.Add("input", &o.input, "intrinsics for sequences without camera.json");
  set.Add("model", &o.model, "back-projection of the frame-0 model (downsampled)", {{}, normals_limits});
  std::vector<std::string> frames_limits = normals_limits;
  frames_limits.push_back("voxel_size");
  set.Add("frames", &o.frames, "back-projection of every tracked frame", {{}, frames_limits});
  set.Add("nonrigid", &o.nonrigid, "non-rigid ICP (paper 3.2)",
          {{"point_to_point_weight", "stiffness_weight", "huber_delta", "neighbours", "sigma_reg", "max_distance",
            "max_normal_angle_deg", "max_color_difference", "max_icp_iterations", "gauss_newton_iterations"},
           {"neighbour_radius", "color_space", "correspondence_candidates", "occlusion_margin", "cg_tolerance",
            "convergence_threshold", "convergence_energy_ratio", "max_step_rotation_deg", "damping", "lm_lambda",
            "coarse_cluster_size", "node_cg_iterations"}});
  set.Add("tracker", &o.tracker, "frame-to-frame tracking: per-frame starts, tearing",
          {{},
           {"flow_min_motion", "flow_min_texture", "flow_texture_noise_ratio", "coarse_max_distance", "coarse_min_motion"}});
  set.Add("actor", &o.actor, "actor segmentation (paper 3.3)",
          {{"proximity_threshold", "seed_pixel"},
           {"seed_max_pixel_distance", "motion_threshold", "motion_window_frames", "min_skin_fraction", "merge_frames",
            "merge_radius"}});
  set.Add("contact", &o.contact, "contact detection (paper 3.4)",
          {{"enter_threshold"},
           {"refine_ends", "hold_margin", "release_window_frames", "offset_from_second_half", "posed_hold_beyond_exit",
            "offset_to_release", "point_band", "min_actor_component", "actor_proximity"}});
  set.Add("object", &o.object, "object segmentation and motion (paper 3.5)",
          {{"neighbourhood_radius", "similarity_sigma", "ransac_threshold", "inlier_threshold", "min_inlier_fraction"},
           {"max_cluster_points", "kmeans_restarts", "min_cluster_fraction", "fragment_motion_ratio",
            "max_fragment_splits", "ransac_iterations", "closer_to_motion_ratio", "closer_to_motion_far_ratio",
            "closer_to_motion_on_hold", "refit_poses", "evidence_frames", "evidence_threshold", "evidence_min_votes",
            "evidence_tangent_plane", "track_iterations", "track_max_distance", "track_max_correction",
            "track_max_color_difference", "hold_contact_on_pose", "join_moved_distance", "track_grow_spacing",
            "track_grow_distance", "track_clear_distance", "track_min_constraint", "track_min_pairs",
            "track_max_points"}});
  set.Add("robot", &o.robot, "grasp primitive, articulation model and robot exports (paper 5)",
          {{},
           {"seed", "plane_distance_threshold", "plane_iterations", "plane_max_points", "planar_min_inlier_fraction",
            "off_plane_min_distance", "off_plane_max_distance", "cluster_tolerance", "min_handle_points",
            "contact_radius", "near_contact_radius", "cylinder_distance_threshold", "noise_factor",
            "cylinder_normal_weight", "cylinder_iterations", "cylinder_min_inlier_fraction", "refine_cylinder",
            "length_percentile", "dense_radius", "min_frames", "trim_frames", "outlier_sigma", "position_tolerance",
            "rotation_tolerance_deg", "prismatic_max_rotation_deg", "min_motion", "range_smoothing"}});
  set.Add("run", &o.run, "seed, threads, frame range", {{}, {"frame_memory_mb"}});
}

InteractionOptions InteractionOptionsOf(const PipelineOptions& o) {
  InteractionOptions io;
  io.actor = o.actor;
  io.contact = o.contact;
  io.object = o.object;
  io.seed = o.run.seed;
  io.keep_static_contacts = o.run.keep_static_contacts;
  return io;
}

namespace {

// Per-frame solver diagnostics: a solver that always stops at its caps is not converging.
Json SummarizeTracking(const std::vector<FrameDiagnostics>& frames, bool growing, bool active_region) {
  Json j;
  j["frames"] = frames.size();
  double total = 0, frame = 0, flow = 0, coarse_level = 0, index = 0, corr = 0, assembly = 0, coarse = 0, cg_s = 0;
  std::vector<double> seconds, cg_residual, energy_initial, energy_final;
  std::vector<int> icp, gauss_newton, cg, correspondences, converged, flow_pairs, coarse_pairs;
  int flow_paired = 0, scene_moved = 0, grown = 0;
  double growth = 0, active = 0;
  std::vector<int> grown_points, active_points;
  for (const FrameDiagnostics& d : frames) {
    active += d.seconds_active;
    active_points.push_back(d.active_points);
    grown += d.grown_points;
    growth += d.seconds_growth;
    grown_points.push_back(d.grown_points);
    total += d.seconds_total;
    frame += d.seconds_frame;
    flow += d.seconds_flow;
    coarse_level += d.seconds_coarse_level;
    index += d.seconds_index;
    corr += d.seconds_correspondences;
    assembly += d.seconds_assembly;
    coarse += d.seconds_coarse;
    cg_s += d.seconds_cg;
    seconds.push_back(d.seconds_total);
    icp.push_back(d.icp_iterations);
    gauss_newton.push_back(d.gauss_newton_iterations);
    cg.push_back(d.cg_iterations);
    cg_residual.push_back(d.cg_relative_residual);
    energy_initial.push_back(d.energy_initial);
    energy_final.push_back(d.energy_final);
    correspondences.push_back(d.correspondences);
    converged.push_back(d.converged ? 1 : 0);
    flow_pairs.push_back(d.flow_pairs);
    coarse_pairs.push_back(d.coarse_correspondences);
    flow_paired += d.flow_pairs > 0 ? 1 : 0;
    scene_moved += d.scene_motion ? 1 : 0;
  }
  j["seconds_total"] = total;
  j["seconds_per_frame"] = frames.empty() ? 0.0 : total / frames.size();
  // Where the registration time goes, summed over frames (reading + back-projection, the
  // optical flow and the coarse level apart).
  j["seconds_by_phase"] = {{"read_backproject", frame}, {"flow", flow},        {"coarse_level", coarse_level},
                           {"kdtree", index},           {"correspondences", corr}, {"assembly", assembly},
                           {"coarse", coarse},          {"cg", cg_s}};
  j["converged_frames"] = std::count(converged.begin(), converged.end(), 1);
  j["flow_pair_frames"] = flow_paired;      // frames where optical flow paired model points
  j["scene_motion_frames"] = scene_moved;   // frames started from the camera's motion
  j["seconds"] = seconds;
  j["icp_iterations"] = icp;
  j["gauss_newton_iterations"] = gauss_newton;
  j["cg_iterations"] = cg;
  j["cg_relative_residual"] = cg_residual;
  j["energy_initial"] = energy_initial;
  j["energy_final"] = energy_final;
  j["correspondences"] = correspondences;
  j["converged"] = converged;
  j["flow_pairs"] = flow_pairs;
  j["coarse_correspondences"] = coarse_pairs;  // pairs of the coarse level (tracker.coarse_spacing)
  if (growing) {  // tracker.grow_distance: the points the model gained, apart
    j["seconds_by_phase"]["growth"] = growth;
    j["grown_points_total"] = grown;
    j["grown_points"] = grown_points;
  }
  if (active_region) {  // tracker.active_hops: the points solved per frame and choosing them
    j["seconds_by_phase"]["active_region"] = active;
    j["active_points"] = active_points;
  }
  return j;
}

}  // namespace

PipelineResult RunTracking(const FrameStore& frames, const PipelineOptions& options, const PipelineHooks& hooks) {
  const RgbdSequenceReader& sequence = frames.sequence();
  if (OptionsToJson(frames.cloud_options()) != OptionsToJson(options.frames))
    throw std::invalid_argument("RunTracking: the frame store back-projects otherwise than options.frames");
  {
    PipelineOptions copy = options;
    OptionSet set;
    BindOptions(set, copy);
    set.Check();
  }
  if (options.run.threads > 0) omp_set_num_threads(options.run.threads);
  Stopwatch total;
  PipelineResult res;
  res.threads = omp_get_max_threads();
  res.sequence_folder = sequence.folder();
  res.sequence_frames = sequence.size();
  res.camera = sequence.camera();
  const int first = options.run.first_frame;
  const int end = options.run.end_frame < 0 ? sequence.size() : options.run.end_frame;
  if (first >= sequence.size() || end > sequence.size()) {
    std::ostringstream s;
    s << "frames " << first << ":" << end << " outside the sequence " << sequence.folder() << " (" << sequence.size()
      << " frames)";
    throw std::invalid_argument(s.str());
  }
  const int last = end - 1;
  if (last - first + 1 < 2) {
    std::ostringstream s;
    s << "sequence too short: " << (last - first + 1) << " frame(s) in range " << first << ":" << end << " of "
      << sequence.folder() << ", need at least 2";
    throw std::runtime_error(s.str());
  }
  res.first_frame = first;
  for (int f = first; f <= last; ++f) res.timestamps.push_back(sequence.timestamp(f));
  // A seed pixel off the image is known now, not after the tracking.
  if (options.actor.seed_pixel.size() == 2) {
    const int u = options.actor.seed_pixel[0], v = options.actor.seed_pixel[1];
    if (u < 0 || v < 0 || u >= res.camera.width || v >= res.camera.height)
      throw std::invalid_argument("actor.seed_pixel=" + std::to_string(u) + "," + std::to_string(v) + " is off the image (" +
                                  std::to_string(res.camera.width) + "x" + std::to_string(res.camera.height) + ")");
  }

  Stopwatch sw;
  res.model = BackProjectFrame(frames.Read(first).images, sequence.camera(), options.model);
  if (res.model.size() < 10)
    throw std::runtime_error("frame " + std::to_string(first) + " of " + sequence.folder() + " gives a model of " +
                             std::to_string(res.model.size()) + " points (no valid depth?)");
  res.stage_seconds.emplace_back("model", sw.seconds());
  LogInfo("model: " + std::to_string(res.model.size()) + " points from frame " + std::to_string(first));

  sw.reset();
  if (hooks.track) {
    res.trajectories = hooks.track(res.model, first, last);
    if (res.trajectories.frames != last - first + 1 || res.trajectories.points != static_cast<int>(res.model.size()))
      throw std::runtime_error("tracking hook returned trajectories of the wrong shape");
    res.tracking = Json::object();
  } else {
    Progress progress("tracking", last - first);
    TrackingCallback cb = [&](const FrameDiagnostics&, int done, int total_frames) {
      progress.Step(done);
      if (hooks.tracking_progress) hooks.tracking_progress(done, total_frames);
    };
    TrackingResult tr = TrackSequence(frames, first, last, res.model, options.nonrigid, options.tracker, cb);
    progress.Finish();
    res.trajectories = std::move(tr.trajectories);
    res.tracking = SummarizeTracking(tr.frames, options.tracker.grow_distance > 0, options.tracker.active_hops > 0);
    if (!tr.grown.empty()) {
      // The gained points join the model: row 0 carried back, pixels where they appeared.
      for (size_t i = 0; i < tr.grown.size(); ++i) res.model.push_back_from(tr.grown, i);
      res.first_rows = std::move(tr.first_rows);
      res.grown_anchors = std::move(tr.grown_anchors);
      LogInfo("tracking: the model gained " + std::to_string(tr.grown.size()) + " points (tracker.grow_distance)");
    }
    // Frames that stop at the update cap are within the budget, not converged: say how many.
    std::ostringstream s;
    s << "tracking: " << tr.frames.size() << " frames, " << res.tracking["converged_frames"].get<long>()
      << " converged, the others stopped at nonrigid.max_icp_iterations = " << options.nonrigid.max_icp_iterations;
    LogInfo(s.str());
  }
  res.stage_seconds.emplace_back("tracking", sw.seconds());
  res.analysis.labels.assign(res.model.size(), 0);  // nothing analysed yet
  res.total_seconds = total.seconds();
  return res;
}

void RunAnalysis(const FrameStore& frames, const PipelineOptions& options, PipelineResult* result) {
  const RgbdSequenceReader& sequence = frames.sequence();
  PipelineResult& res = *result;
  Stopwatch total, sw;
  const int first = res.first_frame;
  std::string stage = "actor";
  try {
    const FrameDepthSource depth = [&](int f) { return frames.Depth(first + f); };
    const FrameCloudSource frame_cloud = [&](int f) {
      PointCloud cloud = frames.UnfilteredCloud(first + f);
      frames.ReadAhead(first + f + 1, FrameStore::Use::kUnfilteredCloud);  // the object stage goes in frame order
      return cloud;
    };
    GainedPoints gained;
    if (!res.first_rows.empty()) {
      gained.first_rows = res.first_rows;
      gained.anchors = res.grown_anchors;
    }
    res.analysis = AnalyzeTrajectories(res.model, res.trajectories, res.camera.width, res.camera.height, InteractionOptionsOf(options),
                                       &res.camera, depth, frame_cloud, &stage, res.first_rows.empty() ? nullptr : &gained);
    for (const auto& s : res.analysis.stage_seconds) res.stage_seconds.push_back(s);

    stage = "robot";
    sw.reset();
    const InteractionAnalysis& a = res.analysis;
    if (!a.interactions.empty()) {
      // The model is downsampled (1 cm voxels): the handle is detected on the full-resolution
      // cloud of the model's frame, which still shows the object at its onset pose as long as
      // nothing moved it before (true for the first interaction; later ones fall back to the
      // segment when the dense points near it do not fit).
      const PointCloud dense = BackProjectFrame(frames.Read(first).images, sequence.camera(), BackProjectOptions{});
      for (size_t k = 0; k < a.interactions.size(); ++k) {
        const RobotInput in = MakeRobotInput(res, k, dense);
        RobotResult rr;
        try {
          rr = AnalyzeInteraction(in, options.robot);
        } catch (const std::exception& e) {
          // One interaction the robot stage cannot model (too few frames, ...) must not fail the
          // run; require_handle asks for the failure.
          if (options.robot.require_handle) throw;
          LogWarning("robot: interaction " + std::to_string(k + 1) + ": " + e.what());
          rr.onset_frame = in.onset_frame;
          rr.offset_frame = in.offset_frame;
          rr.timestamps = in.timestamps;
          rr.contact_point = in.contact_point;
          rr.articulation.reason = std::string("not analysed: ") + e.what();
          rr.grasp_error = e.what();
        }
        std::ostringstream s;
        s << "robot: interaction " << k + 1 << ": joint " << rr.articulation.type << ", "
          << (rr.has_grasp ? "grasp " + rr.grasp.rule : "no grasp (" + rr.grasp_error + ")");
        LogInfo(s.str());
        res.robot.push_back(std::move(rr));
      }
    }
    res.stage_seconds.emplace_back("robot", sw.seconds());
  } catch (const std::exception& e) {
    // The tracking stays: the caller writes it with the failure (cmx run never loses it).
    res.analysis = InteractionAnalysis{};
    res.analysis.labels.assign(res.model.size(), 0);
    res.robot.clear();
    res.analysis_status = "failed";
    res.failed_stage = stage;
    res.error = e.what();
    res.total_seconds += total.seconds();
    throw;
  }
  res.analysis_status = "complete";
  res.total_seconds += total.seconds();
}

PipelineResult RunPipeline(const RgbdSequenceReader& sequence, const PipelineOptions& options, const PipelineHooks& hooks) {
  const FrameStore frames(sequence, options.frames, static_cast<size_t>(options.run.frame_memory_mb) << 20);
  PipelineResult res = RunTracking(frames, options, hooks);
  RunAnalysis(frames, options, &res);
  return res;
}

namespace {

Json Vec3(const Eigen::Vector3f& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json Pose16(const Eigen::Isometry3d& T) {
  Json a = Json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(T.matrix()(r, c));
  return a;
}

}  // namespace

Json RunResultJson(const PipelineResult& r, const PipelineOptions& options) {
  PipelineOptions copy = options;
  OptionSet set;
  BindOptions(set, copy);
  Json j;
  j["parameters"] = set.ToJson();
  j["seed"] = options.run.seed;
  j["threads"] = r.threads;
  j["version"] = CmxVersion();
  j["commit"] = CmxGitCommit();
  Json seq;
  seq["folder"] = r.sequence_folder;
  seq["frames"] = r.trajectories.frames;
  seq["first_frame"] = r.first_frame;
  seq["sequence_frames"] = r.sequence_frames;
  seq["timestamps"] = r.timestamps;
  j["sequence"] = seq;
  j["camera"] = {{"width", r.camera.width}, {"height", r.camera.height}, {"fx", r.camera.fx}, {"fy", r.camera.fy},
                 {"cx", r.camera.cx}, {"cy", r.camera.cy}, {"depth_scale", r.camera.depth_scale}};
  j["model_points"] = r.model.size();
  Json stages = Json::object();
  for (const auto& [name, s] : r.stage_seconds) stages[name] = s;
  j["stage_seconds"] = stages;
  Json object_phases = Json::object();
  for (const auto& [name, s] : r.analysis.object_seconds_by_phase) object_phases[name] = s;
  j["object_seconds_by_phase"] = object_phases;
  j["total_seconds"] = r.total_seconds;
  j["peak_rss_mb"] = PeakRssMb();

  const InteractionAnalysis& a = r.analysis;
  Json actor;
  actor["rule"] = a.actor.rule;
  actor["points"] = a.actor.actor_indices.size();
  actor["component"] = a.actor.actor_component;
  actor["components"] = a.actor.component_sizes.size();
  actor["component_sizes"] = a.actor.component_sizes;
  actor["seed_point"] = a.actor.seed_point;
  if (a.actor.seed_point >= 0) {
    const Eigen::Vector2i px = r.model.pixels[a.actor.seed_point];
    actor["seed_pixel"] = Json::array({px.x(), px.y()});
  }
  j["actor"] = actor;

  auto frame_of = [&](int t) { return r.first_frame + t; };
  auto time_of = [&](int t) { return r.timestamps.at(t); };
  Json contact;
  contact["min_distance"] = a.contact.distance;
  contact["actor_points_left_out"] = a.contact.actor_points_left_out;
  Json intervals = Json::array();
  for (const ContactInterval& ci : a.contact.interactions)
    intervals.push_back({{"onset_frame", frame_of(ci.onset)}, {"offset_frame", frame_of(ci.offset)},
                         {"min_distance", ci.min_distance}});
  contact["intervals"] = intervals;
  Json statics = Json::array();
  for (int c : a.static_contacts) statics.push_back(c);
  contact["static_contacts"] = statics;
  j["contact"] = contact;

  Json inter = Json::array();
  for (size_t k = 0; k < a.interactions.size(); ++k) {
    const ContactInterval& ci = a.contact.interactions[a.interactions[k]];
    const ObjectMotionResult& o = a.objects[k];
    Json e;
    e["onset_frame"] = frame_of(ci.onset);
    e["offset_frame"] = frame_of(ci.offset);
    e["onset_time"] = time_of(ci.onset);
    e["offset_time"] = time_of(ci.offset);
    e["segment_size"] = o.moved ? o.segment.size() : 0;
    e["label"] = k + 2;
    e["contact_file"] = run_file::Contact(static_cast<int>(k) + 1);
    e["poses_file"] = run_file::ObjectPoses(static_cast<int>(k) + 1);
    e["object_moved"] = o.moved;
    e["max_displacement"] = o.max_displacement;
    e["neighbourhood_size"] = o.neighbourhood.size();
    e["cluster_size"] = o.cluster.size();
    e["cluster_motion"] = o.cluster_motion;
    e["other_cluster_motion"] = o.other_motion;
    e["fragment_points"] = o.fragments.size();  // object.min_cluster_fraction: set aside before the final split
    e["closer_to_motion_added"] = o.closer_added;
    e["closer_to_motion_added_on_hold"] = o.closer_added_on_hold;  // of these, over the frames held on the posed object
    e["frame_evidence_added"] = o.evidence_added;
    e["frame_evidence_removed"] = o.evidence_removed;
    e["extended_frames"] = o.extended_frames;  // object.hold_contact_on_pose: frames after the contact's end
    e["tracked_frames"] = o.tracked_frames;    // object.track_on_frames: frames it posed
    e["tracked_model_grown_points"] = o.grown_points;
    e["contact_point_onset"] = Vec3(ci.points.front());
    e["T_cam_local"] = Pose16(o.T_cam_local);
    e["residual_rms"] = o.residual_rms;
    inter.push_back(e);
  }
  j["interactions"] = inter;
  j["tracking"] = r.tracking;
  // What ran: "complete", "not run" (cmx track) or "failed" (the stage and its error; the
  // tracking above is complete either way); no_actor says why a scene had no actor.
  Json status = {{"status", r.analysis_status}};
  if (r.analysis_status == "failed") {
    status["failed_stage"] = r.failed_stage;
    status["error"] = r.error;
  }
  if (!a.no_actor.empty()) status["no_actor"] = a.no_actor;
  j["analysis"] = status;
  return j;
}

RobotInput MakeRobotInput(const PipelineResult& r, size_t k, const PointCloud& dense) {
  const InteractionAnalysis& a = r.analysis;
  const ContactInterval& ci = a.contact.interactions.at(static_cast<size_t>(a.interactions.at(k)));
  const ObjectMotionResult& o = a.objects.at(k);
  RobotInput in;
  in.segment = r.model.Select(o.segment);
  in.motions = o.motion;  // p_t = T * p_onset, onset..offset
  // Where the hand holds the object: the per-frame contact points carried back to the onset
  // pose by the object's motion, their per-axis median. The onset frame's point alone is the
  // noisiest (the hand is still arriving; 43 mm mean error on the drawer at 320x240).
  {
    std::vector<double> xs[3];
    const size_t frames = std::min(ci.points.size(), in.motions.size());
    for (size_t t = 0; t < frames; ++t) {
      const Eigen::Vector3d p = in.motions[t].inverse() * ci.points[t].cast<double>();
      for (int c = 0; c < 3; ++c) xs[c].push_back(p[c]);
    }
    in.contact_point = ci.points.front().cast<double>();
    for (int c = 0; c < 3 && frames > 0; ++c) {
      std::nth_element(xs[c].begin(), xs[c].begin() + static_cast<std::ptrdiff_t>(frames / 2), xs[c].end());
      in.contact_point[c] = xs[c][frames / 2];
    }
  }
  for (int t = ci.onset; t <= ci.offset; ++t) in.timestamps.push_back(r.timestamps.at(static_cast<size_t>(t)));
  in.onset_frame = r.first_frame + ci.onset;
  in.offset_frame = r.first_frame + ci.offset;
  in.dense = dense;
  return in;
}

OutputSpec RunOutputSpec(const std::string& seq_folder, bool force) { return {"run", {seq_folder}, {}, force}; }

void WriteRunFolder(const std::string& out_dir, const PipelineResult& r, const PipelineOptions& options) {
  StagedOutputDir out(out_dir, RunOutputSpec(r.sequence_folder));
  WriteRunFolder(out, r, options);
}

void WriteRunFolder(StagedOutputDir& out, const PipelineResult& r, const PipelineOptions& options) {
  const InteractionAnalysis& a = r.analysis;
  if (r.robot.size() != a.interactions.size())
    throw std::invalid_argument("WriteRunFolder: " + std::to_string(r.robot.size()) + " robot results for " +
                                std::to_string(a.interactions.size()) + " interactions");
  RunFolder run;
  run.model = r.model;
  run.labels = a.labels;
  run.first_rows = r.first_rows;
  run.first_frame = r.first_frame;
  for (size_t k = 0; k < a.interactions.size(); ++k) {
    const ContactInterval& ci = a.contact.interactions[a.interactions[k]];
    const ObjectMotionResult& o = a.objects[k];
    RunInteraction it;
    it.number = static_cast<int>(k) + 1;
    for (int t = ci.onset; t <= ci.offset; ++t) {
      const Eigen::Isometry3d& motion = o.motion[t - ci.onset];
      StampedPose c;
      c.timestamp = r.timestamps.at(t);
      // The local frame moves with the object; its origin is the detected contact point.
      c.pose.linear() = motion.linear() * o.T_cam_local.linear();
      c.pose.translation() = ci.points[t - ci.onset].cast<double>();
      it.contact.push_back(c);
      StampedPose p;
      p.timestamp = r.timestamps.at(t);
      p.pose = motion;
      it.poses.push_back(p);
    }
    // The initial moving cluster of the spectral step, as a mask over model points (cmx render
    // shows it beside the final segment).
    it.cluster.assign(r.model.size(), 0);
    for (int i : o.cluster) it.cluster[static_cast<size_t>(i)] = 1;
    run.interactions.push_back(std::move(it));
  }
  run.result = RunResultJson(r, options);
  WriteRobotOutputs(out.path(), r.robot, options.robot);
  WriteRunFolderFiles(out.path(), run, &r.trajectories);  // the rows as tracked: no copy of the largest output
  out.Commit();
}

}  // namespace cmx
