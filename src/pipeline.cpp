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
}

void BindOptions(OptionSet& set, PipelineOptions& o) {
  set.Add("input", &o.input, "intrinsics for sequences without camera.json");
  set.Add("model", &o.model, "back-projection of the frame-0 model (downsampled)");
  set.Add("frames", &o.frames, "back-projection of every tracked frame");
  set.Add("nonrigid", &o.nonrigid, "non-rigid ICP (paper 3.2)");
  set.Add("tracker", &o.tracker, "frame-to-frame tracking: per-frame starts, tearing");
  set.Add("actor", &o.actor, "actor segmentation (paper 3.3)");
  set.Add("contact", &o.contact, "contact detection (paper 3.4)");
  set.Add("object", &o.object, "object segmentation and motion (paper 3.5)");
  set.Add("robot", &o.robot, "grasp primitive, articulation model and robot exports (paper 5)");
  set.Add("run", &o.run, "seed, threads, frame range");
}

namespace {

// object.extend_while_moving: interval c of `contact` ends where its object stops moving (before
// the next interval), if that is later; the new frames get the object's motion and the last
// contact point carried along with it.
void ExtendWhileObjectMoves(const PointTrajectories& traj, const std::vector<double>& timestamps, size_t c,
                            const PipelineOptions& options, ContactResult* contact, ObjectMotionResult* obj,
                            std::ostringstream* log) {
  ContactInterval& ci = contact->interactions[c];
  const int last = c + 1 < contact->interactions.size() ? contact->interactions[c + 1].onset - 1 : traj.frames - 1;
  const int end = LastMovingFrame(traj, obj->segment, ci.offset, last, options.object.extend_min_speed, timestamps);
  if (end <= ci.offset) return;
  ExtendObjectMotion(traj, ci.onset, end, options.object, options.run.seed + 7919ul * (c + 1), obj);
  const Eigen::Isometry3d back = obj->motion[ci.offset - ci.onset].inverse();
  const Eigen::Vector3d held = back * ci.points.back().cast<double>();  // at the onset pose
  for (int t = ci.offset + 1; t <= end; ++t) ci.points.push_back((obj->motion[t - ci.onset] * held).cast<float>());
  *log << " (still moving: contact " << ci.offset << " -> " << end << ")";
  ci.offset = end;
}

// object.hold_contact_on_pose: interval c of `contact` lasts while the actor stays on its (moved)
// object as the object tracking (through `obj`'s last pose) places it; the object's per-frame
// arrays are then cut back to the interval.
void HoldContactOnObject(const PointTrajectories& traj, const std::vector<int>& actor,
                         const std::vector<uint8_t>& is_actor, size_t c, const PipelineOptions& options,
                         ContactResult* contact, ObjectMotionResult* obj, std::ostringstream* log) {
  ContactInterval& ci = contact->interactions[c];
  const int last = ci.onset + static_cast<int>(obj->motion.size()) - 1;
  PosedContact held;
  held.offset = ci.offset;  // a static contact or nothing tracked after it: the interval as it is
  if (obj->moved && last > ci.offset && !obj->segment.empty())
    held = HoldContactOnPosedObject(traj, actor, obj->segment, ci.onset, ci.offset, last, obj->motion, options.contact);
  const size_t frames = static_cast<size_t>(held.offset - ci.onset + 1);
  obj->motion.resize(frames);
  obj->ransac_inliers.resize(frames);
  obj->motion_inliers.resize(frames);
  obj->residual_rms.resize(frames);
  if (held.offset == ci.offset) return;
  *log << " (held on the posed object: contact " << ci.offset << " -> " << held.offset << ")";
  obj->extended_frames += held.offset - ci.offset;
  if (options.object.closer_to_motion_on_hold) {
    const int added = AddPointsCloserToTheHeldMotion(traj, is_actor, ci.onset, options.object, obj);
    *log << " (closer to the held motion: +" << added << ")";
  }
  ci.points.insert(ci.points.end(), held.points.begin(), held.points.end());
  ci.offset = held.offset;
}

}  // namespace

InteractionAnalysis AnalyzeTrajectories(const PointCloud& model, const PointTrajectories& traj, int image_width,
                                        int image_height, const PipelineOptions& options, const Camera* camera,
                                        const FrameDepthSource& depth, const FrameCloudSource& frame_cloud,
                                        const std::vector<double>& timestamps) {
  if (traj.points != static_cast<int>(model.size()))
    throw std::invalid_argument("AnalyzeTrajectories: " + std::to_string(traj.points) + " trajectories for " +
                                std::to_string(model.size()) + " model points");
  InteractionAnalysis out;
  Stopwatch sw;
  out.actor = SegmentActor({&model, &traj, image_width, image_height}, options.actor);
  out.stage_seconds.emplace_back("actor", sw.seconds());
  {
    std::ostringstream s;
    s << "actor: " << out.actor.actor_indices.size() << " of " << model.size() << " points (rule " << out.actor.rule
      << ", component " << out.actor.actor_component << " of " << out.actor.component_sizes.size() << ")";
    LogInfo(s.str());
  }
  if (out.actor.actor_indices.size() == model.size())
    throw std::runtime_error("actor segmentation: the actor's component is the whole model (no background); "
                             "lower actor.proximity_threshold");

  sw.reset();
  out.contact = DetectContacts({&traj, &out.actor.is_actor}, options.contact);
  out.stage_seconds.emplace_back("contact", sw.seconds());
  LogInfo("contact: " + std::to_string(out.contact.interactions.size()) + " interval(s)");

  sw.reset();
  out.labels.assign(model.size(), 0);
  for (int i : out.actor.actor_indices) out.labels[i] = 1;
  for (size_t c = 0; c < out.contact.interactions.size(); ++c) {
    ContactInterval& ci = out.contact.interactions[c];
    ObjectMotionInput in;
    in.trajectories = &traj;
    in.is_actor = &out.actor.is_actor;
    in.onset = ci.onset;
    in.offset = ci.offset;
    in.contact_point = ci.points.front();
    in.seed = options.run.seed + 1000003ul * (c + 1);
    in.camera = camera;
    in.depth = depth;
    in.frame_cloud = frame_cloud;
    in.normals = &model.normals;
    in.colors = &model.colors;
    const bool hold = options.object.hold_contact_on_pose && options.object.track_on_frames && frame_cloud;
    ObjectMotionResult obj;
    std::ostringstream s;
    for (;;) {
      if (hold)  // track on through the frame before the next interval
        in.track_through = c + 1 < out.contact.interactions.size() ? out.contact.interactions[c + 1].onset - 1 : traj.frames - 1;
      obj = SegmentObject(in, options.object);
      s << "object: contact " << ci.onset << ".." << ci.offset << ": segment " << obj.segment.size()
        << " points, moved " << obj.max_displacement << " m";
      if (!obj.fragments.empty()) s << " (fragments set aside: " << obj.fragments.size() << " points)";
      if (options.object.closer_to_motion_ratio > 0) s << " (closer to the motion: +" << obj.closer_added << ")";
      if (options.object.frame_evidence && depth)
        s << " (frame evidence: +" << obj.evidence_added << " -" << obj.evidence_removed << ")";
      if (!hold) break;
      const int trajectories_offset = ci.offset;
      HoldContactOnObject(traj, out.actor.actor_indices, out.actor.is_actor, c, options, &out.contact, &obj, &s);
      // Held on the posed object to within the gap merge's reach of the next interval: one
      // contact, as the gap merge would have made it had the trajectories shown the hold
      // (kinect drawer seed 4: held to 84, the hand's trajectories back at 85-90, taken for a
      // second, false interaction). The object stage runs again on the joined interval.
      if (ci.offset == trajectories_offset || c + 1 >= out.contact.interactions.size() ||
          out.contact.interactions[c + 1].onset - ci.offset - 1 > options.contact.max_gap_frames)
        break;
      const ContactInterval next = out.contact.interactions[c + 1];
      out.contact.interactions.erase(out.contact.interactions.begin() + static_cast<std::ptrdiff_t>(c + 1));
      for (int t = ci.offset + 1; t < next.onset; ++t) ci.points.push_back(out.contact.point[t]);
      ci.points.insert(ci.points.end(), next.points.begin(), next.points.end());
      ci.offset = next.offset;
      ci.min_distance = std::min(ci.min_distance, next.min_distance);
      in.offset = ci.offset;
      s << " (joined with contact " << next.onset << ".." << next.offset << "); ";
    }
    if (!obj.moved && !options.run.keep_static_contacts) {
      LogInfo(s.str() + " -> nothing moved, not an interaction");
      out.static_contacts.push_back(static_cast<int>(c));
      continue;
    }
    if (options.object.extend_while_moving && obj.moved)
      ExtendWhileObjectMoves(traj, timestamps, c, options, &out.contact, &obj, &s);
    LogInfo(s.str());
    out.interactions.push_back(static_cast<int>(c));
    const int k = static_cast<int>(out.objects.size()) + 1;
    if (k + 1 <= 255 && obj.moved)
      for (int i : obj.segment)
        if (out.labels[i] == 0) out.labels[i] = static_cast<uint8_t>(k + 1);  // an earlier interaction keeps its points
    out.objects.push_back(std::move(obj));
  }
  out.stage_seconds.emplace_back("object", sw.seconds());
  return out;
}

namespace {

// Per-frame solver diagnostics: a solver that always stops at its caps is not converging.
Json SummarizeTracking(const std::vector<FrameDiagnostics>& frames) {
  Json j;
  j["frames"] = frames.size();
  double total = 0, frame = 0, index = 0, corr = 0, assembly = 0, coarse = 0, cg_s = 0;
  std::vector<double> seconds, cg_residual, energy_initial, energy_final;
  std::vector<int> icp, gauss_newton, cg, correspondences, converged;
  int caught_up = 0, rigid_started = 0;
  for (const FrameDiagnostics& d : frames) {
    total += d.seconds_total;
    frame += d.seconds_frame;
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
    caught_up += d.catch_up_iterations > 0 ? 1 : 0;
    rigid_started += d.rigid_starts > 0 ? 1 : 0;
  }
  j["seconds_total"] = total;
  j["seconds_per_frame"] = frames.empty() ? 0.0 : total / frames.size();
  // Where the registration time goes, summed over frames (reading + back-projection apart).
  j["seconds_by_phase"] = {{"read_backproject", frame}, {"kdtree", index}, {"correspondences", corr},
                           {"assembly", assembly}, {"coarse", coarse}, {"cg", cg_s}};
  j["converged_frames"] = std::count(converged.begin(), converged.end(), 1);
  j["catch_up_frames"] = caught_up;  // frames that took updates past nonrigid.max_icp_iterations
  j["rigid_start_frames"] = rigid_started;  // frames where a component started from its rigid motion
  j["seconds"] = seconds;
  j["icp_iterations"] = icp;
  j["gauss_newton_iterations"] = gauss_newton;
  j["cg_iterations"] = cg;
  j["cg_relative_residual"] = cg_residual;
  j["energy_initial"] = energy_initial;
  j["energy_final"] = energy_final;
  j["correspondences"] = correspondences;
  j["converged"] = converged;
  return j;
}

}  // namespace

PipelineResult RunPipeline(const RgbdSequenceReader& sequence, const PipelineOptions& options, const PipelineHooks& hooks) {
  {
    PipelineOptions copy = options;
    OptionSet set;
    BindOptions(set, copy);
    set.Check();
  }
  if (options.object.track_on_frames && options.object.refine_poses_on_frames)  // once per run, not per interaction
    LogWarning("object.refine_poses_on_frames has no effect while object.track_on_frames is on");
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

  Stopwatch sw;
  res.model = BackProjectFrame(sequence.ReadFrame(first), sequence.camera(), options.model);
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
    TrackingResult tr = TrackSequence(sequence, first, last, res.model, options.nonrigid, options.tracker, options.frames, cb);
    progress.Finish();
    res.trajectories = std::move(tr.trajectories);
    res.tracking = SummarizeTracking(tr.frames);
    // Frames that stop at the update cap are within the budget, not converged: say how many.
    std::ostringstream s;
    s << "tracking: " << tr.frames.size() << " frames, " << res.tracking["converged_frames"].get<long>()
      << " converged, the others stopped at nonrigid.max_icp_iterations = " << options.nonrigid.max_icp_iterations;
    LogInfo(s.str());
  }
  res.stage_seconds.emplace_back("tracking", sw.seconds());

  const FrameDepthSource depth = [&](int f) { return sequence.ReadDepth(first + f); };
  const FrameCloudSource frame_cloud = [&](int f) {
    return BackProjectFrame(sequence.ReadFrame(first + f), sequence.camera(), options.frames);
  };
  res.analysis = AnalyzeTrajectories(res.model, res.trajectories, res.camera.width, res.camera.height, options,
                                     &res.camera, depth, frame_cloud, res.timestamps);
  for (const auto& s : res.analysis.stage_seconds) res.stage_seconds.push_back(s);

  sw.reset();
  const InteractionAnalysis& a = res.analysis;
  if (!a.interactions.empty()) {
    // The model is downsampled (1 cm voxels): the handle is detected on the full-resolution
    // cloud of the model's frame, which still shows the object at its onset pose as long as
    // nothing moved it before (true for the first interaction; later ones fall back to the
    // segment when the dense points near it do not fit).
    const PointCloud dense = BackProjectFrame(sequence.ReadFrame(first), sequence.camera(), BackProjectOptions{});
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
        rr = RobotResult{};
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
  res.total_seconds = total.seconds();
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
    e["poses_refined_frames"] = o.refined_frames;
    e["extended_frames"] = o.extended_frames;  // object.extend_while_moving: frames after the contact's end
    e["tracked_frames"] = o.tracked_frames;    // object.track_on_frames: frames it posed
    e["tracked_model_grown_points"] = o.grown_points;
    e["contact_point_onset"] = Vec3(ci.points.front());
    e["T_cam_local"] = Pose16(o.T_cam_local);
    e["residual_rms"] = o.residual_rms;
    inter.push_back(e);
  }
  j["interactions"] = inter;
  j["tracking"] = r.tracking;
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
  run.trajectories = r.trajectories;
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
  WriteRunFolderFiles(out.path(), run);
  out.Commit();
}

}  // namespace cmx
