#include "eval/evaluate.h"
#include "eval/json_path.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "core/check.h"
#include "core/fs.h"
#include "core/json_read.h"
#include "core/log.h"
#include "core/point_kdtree.h"
#include "core/run_folder.h"
#include "core/sequence.h"
#include "core/trajectory_io.h"
#include "eval/articulation_metrics.h"
#include "eval/ground_truth.h"
#include "eval/metrics.h"
#include "robot/robot.h"

namespace cmx {

void EvalOptions::Check() const {
  CheckRange("eval.recall_fraction", recall_fraction, 1e-6, 10.0);
  CheckPositive("eval.max_depth_mismatch", max_depth_mismatch);
  CheckPositive("eval.timestamp_tolerance", timestamp_tolerance);
  CheckRange("eval.epe_bin_mm", epe_bin_mm, 1e-4, 10.0);
}

namespace {

[[noreturn]] void Fail(const std::string& file, const std::string& what) { throw std::runtime_error(file + ": " + what); }

Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

Json StatsJson(const SummaryStats& s, bool with_max, bool with_p90) {
  Json j = Json::object();
  j["mean"] = s.count ? Num(s.mean) : Json(nullptr);
  j["median"] = s.count ? Num(s.median) : Json(nullptr);
  if (with_max) j["max"] = s.count ? Num(s.max) : Json(nullptr);
  if (with_p90) j["p90"] = s.count ? Num(s.p90) : Json(nullptr);
  return j;
}

namespace {

Json NullStats(bool with_max = true, bool with_p90 = false) { return StatsJson(SummaryStats{}, with_max, with_p90); }

// Per-frame poses of a run's TUM file (`path`, as the run folder read it) keyed by SEQ frame
// index; `present` false: the file is missing.
std::vector<std::pair<int, Eigen::Isometry3d>> FramePoses(const std::vector<StampedPose>& poses, bool present,
                                                          const std::string& path, const std::vector<double>& timestamps,
                                                          double tol) {
  if (!present) Fail(path, "missing (the run is incomplete; rerun cmx run)");
  return PosesByFrame(poses, path, timestamps, tol);
}

// Truth of the robot stage for interaction k, in the camera frame (the run's frame). The joint
// comes from interactions.json; the handle from its "handle_part_ids"[0]: the generator's bar
// handles (door, drawer: MakeBarHandle) have their bar along the part's x axis, centred at the
// part origin, so at onset centre = T_cam_world T_world_part(onset) origin, axis = its x
// column. Other handles (the pitcher's rod is not at its part origin) have no handle truth.
RobotTruth RobotTruthOf(const GroundTruth& gt, const Json& interactions_json, const Json& scene_json, size_t k) {
  const GtInteraction& it = gt.interactions[k];
  const Eigen::Isometry3d T_cam_world = gt.T_world_cam.inverse();
  RobotTruth t;
  t.joint_type = it.joint.type;
  t.joint_axis = (T_cam_world.linear() * it.joint.axis).normalized();
  t.joint_pivot = T_cam_world * it.joint.pivot;
  t.range_lo = it.joint.range_lo;
  t.range_hi = it.joint.range_hi;
  t.contact_point = it.contact_points_world.empty() ? Eigen::Vector3d(T_cam_world * it.joint.pivot)
                                                    : Eigen::Vector3d(T_cam_world * it.contact_points_world.front());
  const Json* ij = nullptr;
  if (interactions_json.is_object() && interactions_json.contains("interactions") && interactions_json["interactions"].is_array() &&
      k < interactions_json["interactions"].size())
    ij = &interactions_json["interactions"][k];
  if (!ij || !ij->contains("handle_part_ids") || !(*ij)["handle_part_ids"].is_array() || (*ij)["handle_part_ids"].empty()) return t;
  const GtPart* handle = gt.FindPart(static_cast<int>(JsonInteger((*ij)["handle_part_ids"][0], 1, 65535, gt.folder + "/interactions.json",
                                                                  "interactions[" + std::to_string(k) + "].handle_part_ids[0]")));
  if (!handle || handle->name == "pitcher_handle" || it.onset_frame < 0 ||
      it.onset_frame >= static_cast<int>(handle->T_world_part.size()))
    return t;
  const Eigen::Isometry3d T = T_cam_world * handle->T_world_part[static_cast<size_t>(it.onset_frame)];
  t.has_handle = true;
  t.handle_center = T.translation();
  t.handle_axis = T.linear().col(0);
  if (scene_json.contains("object") && scene_json["object"].is_object() && scene_json["object"].contains("handle_radius") &&
      scene_json["object"]["handle_radius"].is_number())
    t.handle_radius = scene_json["object"]["handle_radius"].get<double>();
  return t;
}

// Smallest distance between a point of `a_in` and a point of `b_in` [m]; NaN when either is
// empty. Symmetric, so: a kd-tree on the smaller set S; an upper bound d from a strided sample
// of the larger set L; then only the points of L inside S's bounding box grown by d can do
// better and are queried. Exact, and far cheaper than querying all of L every frame.
double MinDistance(const std::vector<Eigen::Vector3f>& a_in, const std::vector<Eigen::Vector3f>& b_in) {
  if (a_in.empty() || b_in.empty()) return NAN;
  const auto& S = a_in.size() <= b_in.size() ? a_in : b_in;
  const auto& L = a_in.size() <= b_in.size() ? b_in : a_in;
  const PointKdTree tree(S);
  float best2 = std::numeric_limits<float>::infinity();
  auto query = [&](const Eigen::Vector3f& p) {
    float d2 = std::numeric_limits<float>::infinity();
    tree.Nearest(p, std::numeric_limits<float>::infinity(), &d2);
    best2 = std::min(best2, d2);
  };
  const size_t stride = std::max<size_t>(1, L.size() / 256);
  for (size_t i = 0; i < L.size(); i += stride) query(L[i]);
  Eigen::Vector3f lo = S[0], hi = S[0];
  for (const Eigen::Vector3f& p : S) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const float d = std::sqrt(best2);
  lo.array() -= d;
  hi.array() += d;
  for (const Eigen::Vector3f& p : L)
    if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) query(p);
  return std::sqrt(static_cast<double>(best2));
}

double JsonNumberOr(const Json& j, const char* key, double fallback) {
  return (j.is_object() && j.contains(key) && j.at(key).is_number()) ? j.at(key).get<double>() : fallback;
}

}  // namespace

EvaluationResult EvaluateRunDetailed(const std::string& seq_dir, const std::string& run_dir, const EvalOptions& options) {
  options.Check();
  Stopwatch watch;
  if (!IsDirectory(run_dir)) Fail(run_dir, "not a folder (expected a RUN/ written by cmx run)");
  if (!IsDirectory(seq_dir)) Fail(seq_dir, "not a folder (expected a SEQ/ written by cmx synth)");

  // --- inputs -----------------------------------------------------------------------------
  const RunFolder run = ReadRunFolder(run_dir, "");
  const std::string result_file = RunFilePath(run_dir, run_file::kResult);
  const std::string model_file = RunFilePath(run_dir, run_file::kModel);
  const Json& result = run.result;
  const GroundTruth gt = LoadGroundTruth(seq_dir);

  const Json& rs = result["sequence"];
  const int F = run.frames();
  const int f0 = run.first_frame;
  // Bad pair, first by the frames: the run must lie inside the sequence and share its timestamps.
  if (int64_t{f0} + F > gt.frames)
    Fail(result_file, "the run covers frames " + std::to_string(f0) + ".." + std::to_string(int64_t{f0} + F - 1) + " but " +
                          seq_dir + " has " + std::to_string(gt.frames) + " frames: a run of another sequence?");
  for (int i = 0; i < static_cast<int>(run.timestamps.size()); ++i) {
    const double t = run.timestamps[static_cast<size_t>(i)];
    if (std::abs(t - gt.timestamps[static_cast<size_t>(f0 + i)]) > options.timestamp_tolerance) {
      std::ostringstream s;
      s << "timestamp of frame " << f0 + i << " is " << std::fixed << std::setprecision(6) << t << " but " << seq_dir
        << " has " << gt.timestamps[static_cast<size_t>(f0 + i)] << ": a run of another sequence";
      Fail(result_file, s.str());
    }
  }
  if (rs.contains("folder") && rs["folder"].is_string()) {  // moved folders are fine: only a hint
    std::error_code e1, e2;
    const auto a = std::filesystem::weakly_canonical(rs["folder"].get<std::string>(), e1);
    const auto b = std::filesystem::weakly_canonical(seq_dir, e2);
    if (!e1 && !e2 && a != b) LogVerbose("eval: the run was made from " + a.string() + ", scoring against " + b.string());
  }
  const RgbdSequenceReader seq(seq_dir);
  if (seq.size() != gt.frames)
    Fail(seq_dir, "holds " + std::to_string(seq.size()) + " frames but groundtruth/parts.json says " + std::to_string(gt.frames));
  for (const char* where : {"camera", "sequence"}) {  // a camera stored by the run must be the SEQ's
    const Json* cam = nullptr;
    if (std::string(where) == "camera" && result.contains("camera")) cam = &result["camera"];
    if (std::string(where) == "sequence" && rs.contains("camera")) cam = &rs["camera"];
    if (!cam || !cam->is_object()) continue;
    const Camera& c = seq.camera();
    const double want[] = {double(c.width), double(c.height), c.fx, c.fy, c.cx, c.cy};
    const char* keys[] = {"width", "height", "fx", "fy", "cx", "cy"};
    for (int k = 0; k < 6; ++k)
      if (cam->contains(keys[k]) && std::abs(JsonNumberOr(*cam, keys[k], want[k]) - want[k]) > 1e-6)
        Fail(result_file, std::string("camera ") + keys[k] + " differs from " + seq_dir + "/camera.json: a run of another sequence");
  }

  const PointCloud& model = run.model;
  const int P = static_cast<int>(model.size());
  const std::vector<uint8_t>& labels = run.labels;
  auto tracked = [&](int t, int i) { return run.trajectories.at(t, i); };
  // A model that grew: each point is scored from the row where it was first seen.
  auto first_row = [&](int i) { return run.first_rows.empty() ? 0 : run.first_rows[static_cast<size_t>(i)]; };

  // Bad pair, by the geometry: the model's depth at its pixels must be the SEQ's depth of the
  // reference frame (same scene, same noise draw) up to downsampling and quantisation; the
  // points the model gained later are checked in the frames they were first seen.
  {
    const RgbdFrame frame = seq.ReadFrame(f0);
    std::vector<double> diff;
    for (int i = 0; i < P; ++i) {
      if (first_row(i) != 0) continue;
      const Eigen::Vector2i px = model.pixels[static_cast<size_t>(i)];
      if (px.x() < 0 || px.y() < 0 || px.x() >= frame.depth.width || px.y() >= frame.depth.height)
        Fail(model_file, "point " + std::to_string(i) + " has pixel (" + std::to_string(px.x()) + ", " + std::to_string(px.y()) +
                             ") outside the " + std::to_string(frame.depth.width) + "x" + std::to_string(frame.depth.height) +
                             " images of " + seq_dir + ": a run of another sequence");
      const float z = *frame.depth.at(px.x(), px.y());
      diff.push_back(z > 0 ? std::abs(static_cast<double>(model.points[static_cast<size_t>(i)].z()) - z) : 1.0);
    }
    std::vector<int> rows(run.first_rows);
    std::sort(rows.begin(), rows.end());
    rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
    for (int r : rows) {
      if (r == 0) continue;
      const RgbdFrame later = seq.ReadFrame(f0 + r);
      for (int i = 0; i < P; ++i) {
        if (first_row(i) != r) continue;
        const Eigen::Vector2i px = model.pixels[static_cast<size_t>(i)];
        if (px.x() < 0 || px.y() < 0 || px.x() >= later.depth.width || px.y() >= later.depth.height)
          Fail(model_file, "point " + std::to_string(i) + " has pixel (" + std::to_string(px.x()) + ", " +
                               std::to_string(px.y()) + ") outside the images of " + seq_dir + ": a run of another sequence");
        const float z = *later.depth.at(px.x(), px.y());
        diff.push_back(z > 0 ? std::abs(static_cast<double>(tracked(r, i).z()) - z) : 1.0);
      }
    }
    const double med = Quantile(diff, 0.5);
    if (med > options.max_depth_mismatch) {
      std::ostringstream s;
      s << "model points are " << std::setprecision(3) << med * 1000 << " mm (median) off the depth of frame " << f0 << " of "
        << seq_dir << ": a run of another sequence";
      Fail(model_file, s.str());
    }
  }

  std::vector<int> pixel_frames;
  for (int r : run.first_rows) pixel_frames.push_back(f0 + r);
  const ModelPointTruth truth = ComputeModelPointTruth(gt, model.pixels, pixel_frames, seq_dir, f0);
  std::vector<Eigen::Vector3d> p_cam_ref(static_cast<size_t>(P));
  for (int i = 0; i < P; ++i) p_cam_ref[static_cast<size_t>(i)] = gt.T_world_cam.inverse() * truth.p_world[static_cast<size_t>(i)];
  // Camera-frame motion of every part from the reference frame to frame f.
  auto part_motions = [&](int f) {
    std::vector<Eigen::Isometry3d> m;
    for (const GtPart& p : gt.parts) m.push_back(gt.PartMotionCam(p, f0, f));
    return m;
  };
  auto true_pos = [&](const std::vector<Eigen::Isometry3d>& motions, int i) {
    return motions[static_cast<size_t>(truth.part_index[static_cast<size_t>(i)])] * p_cam_ref[static_cast<size_t>(i)];
  };

  // Truth classes of the model points.
  enum Cls : uint8_t { kNone = 0, kActor, kObject, kBackground };
  std::vector<uint8_t> cls(static_cast<size_t>(P), kNone);
  std::vector<bool> moved_part(gt.parts.size(), false);
  for (const GtInteraction& it : gt.interactions)
    for (int id : it.moved_part_ids)
      for (size_t k = 0; k < gt.parts.size(); ++k)
        if (gt.parts[k].id == id) moved_part[k] = true;
  for (int i = 0; i < P; ++i) {
    if (!truth.valid(static_cast<size_t>(i))) continue;
    const size_t k = static_cast<size_t>(truth.part_index[static_cast<size_t>(i)]);
    cls[static_cast<size_t>(i)] = gt.parts[k].role == "actor" ? kActor : moved_part[k] ? kObject : kBackground;
  }

  Json metrics = Json::object();
  Json frames_json = Json::object();
  // --- scene identity ----------------------------------------------------------------------
  // The effective scene is copied by cmx synth to SEQ/groundtruth/scene.json (or SEQ/scene.json).
  Json scene_json = Json::object();
  std::string scene_file;
  for (const std::string& f : {seq_dir + "/scene.json", gt.folder + "/scene.json"}) {
    if (!PathExists(f)) continue;
    try {
      scene_json = ReadJsonFile(f);
      if (!scene_json.is_object()) scene_json = Json::object();
      scene_file = f;
      break;
    } catch (const std::exception& e) {
      LogWarning(std::string("ignoring unreadable scene copy: ") + e.what());
    }
  }
  std::string scene_name = JsonStringOr(scene_json, "name", std::string(), scene_file);
  if (scene_name.empty()) scene_name = gt.scene;
  if (scene_name.empty()) scene_name = JsonStringOr(result, "scene", std::string(), result_file);
  if (scene_name.empty()) {
    std::string s = seq_dir;
    while (!s.empty() && s.back() == '/') s.pop_back();
    scene_name = s.substr(s.find_last_of('/') == std::string::npos ? 0 : s.find_last_of('/') + 1);
  }
  metrics["scene"] = scene_name;
  metrics["frames"] = F;
  metrics["threads"] = result.contains("threads") ? result["threads"] : Json(nullptr);
  metrics["noise"] = scene_json.contains("noise") ? scene_json["noise"] : Json(nullptr);
  metrics["seed"] = scene_json.contains("seed") ? scene_json["seed"] : Json(nullptr);

  // --- interactions --------------------------------------------------------------------------
  std::vector<FrameInterval> true_iv, det_iv;
  for (const GtInteraction& it : gt.interactions) true_iv.push_back({it.onset_frame, it.offset_frame});
  for (const RunInteraction& di : run.interactions) det_iv.push_back({di.onset_frame, di.offset_frame});
  const IntervalMatching match = MatchIntervals(true_iv, det_iv);
  auto ms = [&](int fa, int fb) { return 1000.0 * (gt.timestamps[static_cast<size_t>(fa)] - gt.timestamps[static_cast<size_t>(fb)]); };

  // Robot stage scores: only for runs that wrote robot.json (older runs still evaluate).
  std::vector<RobotSummary> robot_est;
  Json interactions_json = Json::object();
  const std::string robot_file = run_dir + "/robot.json";
  const bool has_robot = PathExists(robot_file);
  if (has_robot) {
    robot_est = ReadRobotJson(robot_file);
    if (robot_est.size() != det_iv.size())
      Fail(robot_file, std::to_string(robot_est.size()) + " interactions, result.json has " + std::to_string(det_iv.size()));
    interactions_json = ReadJsonFile(gt.folder + "/interactions.json");
  }

  Json ints = Json::array(), ints_frames = Json::array();
  for (size_t k = 0; k < gt.interactions.size(); ++k) {
    const GtInteraction& it = gt.interactions[k];
    Json m = Json::object(), mf = Json::object();
    const int d = match.detected_of_true[k];
    std::vector<int> true_seg;
    for (int i = 0; i < P; ++i) {
      const int pi = truth.part_index[static_cast<size_t>(i)];
      if (pi >= 0 && std::find(it.moved_part_ids.begin(), it.moved_part_ids.end(), gt.parts[static_cast<size_t>(pi)].id) != it.moved_part_ids.end())
        true_seg.push_back(i);
    }
    m["detected"] = d >= 0;
    m["object"] = it.object;
    m["true_onset_frame"] = it.onset_frame;
    m["true_offset_frame"] = it.offset_frame;
    m["true_segment_size"] = static_cast<int>(true_seg.size());
    mf["object"] = it.object;
    mf["true_interval"] = {it.onset_frame, it.offset_frame};
    if (d < 0) {
      m["onset_error_frames"] = nullptr;
      m["offset_error_frames"] = nullptr;
      m["contact_point_error_mm"] = NullStats();
      m["segmentation_iou"] = 0.0;  // nothing predicted: a miss scores 0, never "no value"
      m["rotation_error_deg"] = NullStats();
      m["translation_error_mm"] = NullStats();
      m["add_mm"] = NullStats();
      m["onset_error_ms"] = nullptr;
      m["offset_error_ms"] = nullptr;
      m["bop_recall"] = 0.0;
      m["adds_mm"] = NullStats();
      m["translation_error_camera_origin_mm"] = NullStats();
      m["add_recall"] = 0.0;
      m["adds_recall"] = 0.0;
      m["add_auc"] = 0.0;
      m["adds_auc"] = 0.0;
      m["detected_index"] = nullptr;
      if (has_robot) m["robot"] = nullptr;  // nothing detected: no estimate to score
      ints.push_back(m);
      ints_frames.push_back(mf);
      continue;
    }
    const RunInteraction& di = run.interactions[static_cast<size_t>(d)];
    const FrameInterval dv = det_iv[static_cast<size_t>(d)];
    const OnsetOffsetError e = IntervalError(true_iv[k], dv);
    m["detected_index"] = d + 1;  // K of contact_K.txt
    m["onset_error_frames"] = e.onset_frames;
    m["offset_error_frames"] = e.offset_frames;
    m["onset_error_ms"] = ms(dv.first, it.onset_frame);
    m["offset_error_ms"] = ms(dv.last, it.offset_frame);
    m["detected_onset_frame"] = dv.first;
    m["detected_offset_frame"] = dv.last;
    mf["detected_interval"] = {dv.first, dv.last};

    // Contact point error, per frame in contact in both.
    std::vector<double> cerr;
    Json cframes = Json::array(), cerrs = Json::array();
    if (!it.contact_points_world.empty()) {
      for (const auto& [f, T] : FramePoses(di.contact, di.has_contact, RunFilePath(run_dir, di.contact_file), gt.timestamps,
                                                options.timestamp_tolerance)) {
        if (f < it.onset_frame || f > it.offset_frame) continue;
        const Eigen::Vector3d truth_cam = gt.T_world_cam.inverse() * it.contact_points_world[static_cast<size_t>(f - it.onset_frame)];
        const double err = 1000.0 * (T.translation() - truth_cam).norm();
        cerr.push_back(err);
        cframes.push_back(f);
        cerrs.push_back(Num(err));
      }
    }
    m["contact_point_error_mm"] = StatsJson(Summarize(cerr));
    m["contact_frames"] = static_cast<int>(cerr.size());
    mf["contact_frames"] = cframes;
    mf["contact_point_error_mm"] = cerrs;

    // Segmentation IoU over model points.
    std::vector<int> pred_seg;
    const int label = di.label;
    for (int i = 0; i < P; ++i)
      if (labels[static_cast<size_t>(i)] == label) pred_seg.push_back(i);
    m["segmentation_iou"] = IndexSetIoU(pred_seg, true_seg);
    m["predicted_segment_size"] = static_cast<int>(pred_seg.size());
    // Where the segment's points are, by true part: what it misses and what it wrongly takes.
    {
      std::vector<int> in_part(gt.parts.size(), 0), of_part(gt.parts.size(), 0);
      int unlabelled = 0;
      for (int i = 0; i < P; ++i) {
        const int pi = truth.part_index[static_cast<size_t>(i)];
        if (pi >= 0) ++of_part[static_cast<size_t>(pi)];
      }
      for (int i : pred_seg) {
        const int pi = truth.part_index[static_cast<size_t>(i)];
        if (pi >= 0) ++in_part[static_cast<size_t>(pi)];
        else ++unlabelled;
      }
      Json by_part = Json::object();
      for (size_t q = 0; q < gt.parts.size(); ++q) {
        const bool moved = std::find(it.moved_part_ids.begin(), it.moved_part_ids.end(), gt.parts[q].id) != it.moved_part_ids.end();
        if (in_part[q] == 0 && !moved) continue;
        by_part[gt.parts[q].name] = {{"in_segment", in_part[q]}, {"model_points", of_part[q]}, {"moved", moved}};
      }
      if (unlabelled > 0) by_part["(no part)"] = {{"in_segment", unlabelled}};
      m["segment_by_part"] = by_part;
    }

    // Pose error over the frames of the true interval that have an estimate; both motions are
    // taken relative to the first such frame (the run's poses are relative to its own onset).
    std::vector<std::pair<int, Eigen::Isometry3d>> est;
    for (const auto& fp : FramePoses(di.poses, di.has_poses, RunFilePath(run_dir, di.poses_file), gt.timestamps,
                                     options.timestamp_tolerance))
      if (fp.first >= it.onset_frame && fp.first <= it.offset_frame) est.push_back(fp);
    std::vector<double> rot, tra, add, adds, tra_cam;
    Json pf = Json::array(), pr = Json::array(), pt = Json::array(), pa = Json::array(), pas = Json::array(),
         pt_cam = Json::array();
    double diameter = 0;
    if (!est.empty()) {
      const int first = est.front().first;
      const GtPart* part = gt.FindPart(it.moved_part_ids.front());
      std::vector<Eigen::Vector3d> seg_first;  // true segment at the evaluated first frame, camera frame
      const std::vector<Eigen::Isometry3d> mot_first = part_motions(first);
      for (int i : true_seg) seg_first.push_back(true_pos(mot_first, i));
      diameter = DiameterMm(seg_first);
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // the object's own frame: its centroid at `first`
      for (const Eigen::Vector3d& p : seg_first) centroid += p;
      if (!seg_first.empty()) centroid /= static_cast<double>(seg_first.size());
      for (const auto& [f, T] : est) {
        const Eigen::Isometry3d T_est = RebaseMotion(T, est.front().second);
        const Eigen::Isometry3d T_true = gt.PartMotionCam(*part, first, f);
        const double r = RotationErrorDeg(T_est.linear(), T_true.linear());
        // At the object's centroid, as for other tools' poses (external.cpp): a rotation error is
        // not multiplied by the object's distance from the camera. The camera-origin value beside.
        const double tr = seg_first.empty() ? NAN : PointTranslationErrorMm(T_est, T_true, centroid);
        const double t_cam = TranslationErrorMm(T_est, T_true);
        const double a = seg_first.empty() ? NAN : AddMm(T_est, T_true, seg_first);
        const double as = seg_first.empty() ? NAN : AddSMm(T_est, T_true, seg_first);
        pf.push_back(f);
        pr.push_back(Num(r));
        pt.push_back(Num(tr));
        pa.push_back(Num(a));
        pas.push_back(Num(as));
        pt_cam.push_back(Num(t_cam));
        if (f == first) continue;  // identity against identity by construction: not a measurement
        rot.push_back(r);
        tra.push_back(tr);
        add.push_back(a);
        adds.push_back(as);
        tra_cam.push_back(t_cam);
      }
    }
    m["rotation_error_deg"] = StatsJson(Summarize(rot));
    m["translation_error_mm"] = StatsJson(Summarize(tra));
    m["add_mm"] = StatsJson(Summarize(add));
    m["bop_recall"] = AddRecall(add, diameter, options.recall_fraction);  // = add_recall (its first name)
    m["adds_mm"] = StatsJson(Summarize(adds));
    m["translation_error_camera_origin_mm"] = StatsJson(Summarize(tra_cam));
    m["add_recall"] = AddRecall(add, diameter, options.recall_fraction);
    m["adds_recall"] = AddRecall(adds, diameter, options.recall_fraction);
    m["add_auc"] = AccuracyAuc(add);
    m["adds_auc"] = AccuracyAuc(adds);
    m["object_diameter_mm"] = diameter;
    m["pose_frames"] = static_cast<int>(rot.size());
    mf["pose_frames"] = pf;
    mf["rotation_error_deg"] = pr;
    mf["translation_error_mm"] = pt;
    mf["add_mm"] = pa;
    mf["adds_mm"] = pas;
    mf["translation_error_camera_origin_mm"] = pt_cam;
    if (has_robot) {
      const RobotSummary& est_k = robot_est[static_cast<size_t>(d)];
      m["robot"] = RobotScoresToJson(est_k, ScoreRobot(est_k, RobotTruthOf(gt, interactions_json, scene_json, k)));
    }
    ints.push_back(m);
    ints_frames.push_back(mf);
  }
  metrics["interactions"] = ints;
  metrics["false_interactions"] = match.false_interactions;
  Json false_ivs = Json::array();
  for (size_t d = 0; d < det_iv.size(); ++d)
    if (match.true_of_detected[d] < 0) false_ivs.push_back({det_iv[d].first, det_iv[d].last});
  metrics["false_interaction_intervals"] = false_ivs;

  // Actor IoU over model points.
  std::vector<int> pred_actor, true_actor;
  for (int i = 0; i < P; ++i) {
    if (labels[static_cast<size_t>(i)] == 1) pred_actor.push_back(i);
    if (cls[static_cast<size_t>(i)] == kActor) true_actor.push_back(i);
  }
  metrics["actor_iou"] = IndexSetIoU(pred_actor, true_actor);

  LogVerbose("eval: inputs and interactions " + std::to_string(watch.seconds()) + " s");
  // --- tracking EPE over all frames and valid points ---------------------------------------
  StreamingStats s_all(options.epe_bin_mm), s_actor(options.epe_bin_mm), s_obj(options.epe_bin_mm), s_bg(options.epe_bin_mm);
  Json fr = Json::array(), e_all = Json::array(), e_act = Json::array(), e_obj = Json::array(), e_bg = Json::array();
  Json cd_est = Json::array(), cd_true = Json::array();
  std::vector<Eigen::Vector3f> a_est, b_est, a_true, b_true;
  // The run's own per-frame actor-to-background distance (result.json contact.min_distance [m])
  // when it wrote one: that is what its contact detection thresholded. Else from the trajectories.
  std::vector<double> run_distance;
  {
    const Json& md = result.contains("contact") && result["contact"].is_object() && result["contact"].contains("min_distance")
                         ? result["contact"]["min_distance"] : Json();
    if (md.is_array() && static_cast<int>(md.size()) == F)
      for (const Json& x : md) run_distance.push_back(x.is_number() ? x.get<double>() : NAN);
  }
  // Per rigid part and frame: median EPE of its model points (where the tracker loses what).
  std::vector<std::vector<double>> part_err(gt.parts.size());
  Json e_part = Json::object();
  for (const GtPart& p : gt.parts) e_part[p.name] = Json::array();
  for (int t = 0; t < F; ++t) {
    const int f = f0 + t;
    const std::vector<Eigen::Isometry3d> mot = part_motions(f);
    for (auto& v : part_err) v.clear();
    double sum[4] = {0, 0, 0, 0};
    long cnt[4] = {0, 0, 0, 0};
    a_est.clear(), b_est.clear(), a_true.clear(), b_true.clear();
    for (int i = 0; i < P; ++i) {
      const Eigen::Vector3f x = tracked(t, i);
      if (options.contact_distance_series) (labels[static_cast<size_t>(i)] == 1 ? a_est : b_est).push_back(x);
      const uint8_t c = cls[static_cast<size_t>(i)];
      if (c == kNone || t < first_row(i)) continue;
      const Eigen::Vector3d y = true_pos(mot, i);
      if (options.contact_distance_series) (c == kActor ? a_true : b_true).push_back(y.cast<float>());
      const double err = 1000.0 * (x.cast<double>() - y).norm();
      if (!std::isfinite(err)) continue;
      s_all.Add(err);
      part_err[static_cast<size_t>(truth.part_index[static_cast<size_t>(i)])].push_back(err);
      (c == kActor ? s_actor : c == kObject ? s_obj : s_bg).Add(err);
      sum[0] += err, ++cnt[0];
      sum[c] += err, ++cnt[c];
    }
    fr.push_back(f);
    auto mean = [&](int c) { return cnt[c] ? Json(sum[c] / static_cast<double>(cnt[c])) : Json(nullptr); };
    e_all.push_back(mean(0));
    e_act.push_back(mean(kActor));
    e_obj.push_back(mean(kObject));
    e_bg.push_back(mean(kBackground));
    for (size_t k = 0; k < gt.parts.size(); ++k)
      e_part[gt.parts[k].name].push_back(part_err[k].empty() ? Json(nullptr) : Json(Summarize(part_err[k]).median));
    if (options.contact_distance_series) {
      cd_est.push_back(run_distance.empty() ? Num(1000.0 * MinDistance(a_est, b_est)) : Num(1000.0 * run_distance[static_cast<size_t>(t)]));
      cd_true.push_back(Num(1000.0 * MinDistance(a_true, b_true)));
    }
  }
  LogVerbose("eval: tracking EPE and contact distance " + std::to_string(watch.seconds()) + " s");
  metrics["tracking_epe_mm"] = {{"all", StatsJson(s_all.Summary(), false, true)},
                                {"actor", StatsJson(s_actor.Summary(), false, true)},
                                {"background", StatsJson(s_bg.Summary(), false, true)},
                                {"object", StatsJson(s_obj.Summary(), false, true)}};
  // --- runtime -------------------------------------------------------------------------------
  // Taken from result.json as written by cmx run; fields it lacks are null (with a warning).
  Json runtime = Json::object();
  if (result.contains("stage_seconds") && result["stage_seconds"].is_object()) {
    double total = 0;
    for (const auto& [stage, s] : result["stage_seconds"].items())
      if (s.is_number()) total += s.get<double>();
    runtime["total"] = result.contains("total_seconds") && result["total_seconds"].is_number() ? result["total_seconds"].get<double>() : total;
    for (const auto& [stage, s] : result["stage_seconds"].items()) runtime[stage] = s;
  } else {
    LogWarning(result_file + ": no stage_seconds; runtime_s.total and fps are null");
    runtime["total"] = nullptr;
  }
  metrics["runtime_s"] = runtime;
  metrics["fps"] = runtime["total"].is_number() && runtime["total"].get<double>() > 0 ? Json(F / runtime["total"].get<double>()) : Json(nullptr);
  metrics["peak_rss_mb"] = result.contains("peak_rss_mb") && result["peak_rss_mb"].is_number() ? result["peak_rss_mb"] : Json(nullptr);
  if (metrics["peak_rss_mb"].is_null()) LogWarning(result_file + ": no peak_rss_mb; metrics peak_rss_mb is null");

  // --- added keys ----------------------------------------------------------------------------
  metrics["sequence"] = seq_dir;
  metrics["run"] = run_dir;
  metrics["first_frame"] = f0;
  metrics["model_points"] = P;
  metrics["truth_points"] = static_cast<int>(std::count_if(cls.begin(), cls.end(), [](uint8_t c) { return c != kNone; }));
  metrics["detected_interactions"] = static_cast<int>(det_iv.size());
  metrics["run_seed"] = result.contains("seed") ? result["seed"] : Json(nullptr);
  metrics["run_commit"] = JsonStringOr(result, "commit", std::string(), result_file);
  metrics["eval_commit"] = CmxGitCommit();
  metrics["parameters"] = result.contains("parameters") ? result["parameters"] : Json::object();
  metrics["eval_parameters"] = [&] {
    Json j = Json::object();
    EvalOptions o = options;
    o.ForEachField([&](const char* key, auto& v, const char*) { j[key] = v; });
    return j;
  }();

  frames_json["scene"] = scene_name;
  frames_json["frames"] = fr;
  Json tsj = Json::array();
  for (int t = 0; t < F; ++t) tsj.push_back(gt.timestamps[static_cast<size_t>(f0 + t)]);
  frames_json["timestamps"] = tsj;
  frames_json["tracking_epe_mm"] = {{"all", e_all}, {"actor", e_act}, {"background", e_bg}, {"object", e_obj}};
  frames_json["tracking_epe_median_by_part_mm"] = e_part;
  frames_json["contact_threshold_mm"] = 1000.0 * gt.contact_threshold;
  frames_json["contact_distance_mm"] = {{"estimated", cd_est}, {"true", cd_true}};
  frames_json["contact_distance_source"] = run_distance.empty() ? "trajectories" : "result.json contact.min_distance";
  Json tiv = Json::array(), div = Json::array();
  for (const auto& iv : true_iv) tiv.push_back({iv.first, iv.last});
  for (const auto& iv : det_iv) div.push_back({iv.first, iv.last});
  frames_json["true_intervals"] = tiv;
  frames_json["detected_intervals"] = div;
  frames_json["interactions"] = ints_frames;
  return {metrics, frames_json};
}

Json EvaluateRun(const std::string& seq_dir, const std::string& run_dir, const EvalOptions& options) {
  return EvaluateRunDetailed(seq_dir, run_dir, options).metrics;
}

void WriteEvaluation(const std::string& run_dir, const EvaluationResult& result) {
  WriteJsonFile(run_dir + "/metrics.json", result.metrics);
  WriteJsonFile(run_dir + "/metrics_frames.json", result.frames);
}

namespace {
std::string Fmt(const Json& v, int prec = 2) {
  if (v.is_null()) return "-";
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  if (v.is_number_integer()) return std::to_string(v.get<long>());
  if (v.is_number()) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(prec) << v.get<double>();
    return s.str();
  }
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}
}  // namespace

std::string FormatMetricsTable(const Json& m) {
  std::ostringstream s;
  auto row = [&](const std::string& name, const std::string& value) { s << "  " << std::left << std::setw(36) << name << value << "\n"; };
  s << "scene " << Fmt(m.value("scene", Json(""))) << ", " << Fmt(At(m, {"frames"})) << " frames, noise " << Fmt(At(m, {"noise"}))
    << ", seed " << Fmt(At(m, {"seed"})) << "\n";
  const Json ints = m.value("interactions", Json::array());
  for (size_t k = 0; k < ints.size(); ++k) {
    const Json& it = ints[k];
    s << "interaction " << k + 1 << " (" << Fmt(it.value("object", Json(""))) << "):\n";
    row("detected", Fmt(At(it, {"detected"})));
    row("onset / offset error [frames]", Fmt(At(it, {"onset_error_frames"})) + " / " + Fmt(At(it, {"offset_error_frames"})));
    row("onset / offset error [ms]", Fmt(At(it, {"onset_error_ms"}), 1) + " / " + Fmt(At(it, {"offset_error_ms"}), 1));
    row("contact point error mean/max [mm]", Fmt(At(it, {"contact_point_error_mm", "mean"})) + " / " + Fmt(At(it, {"contact_point_error_mm", "max"})));
    row("segmentation IoU", Fmt(At(it, {"segmentation_iou"}), 3));
    row("rotation error mean/max [deg]", Fmt(At(it, {"rotation_error_deg", "mean"})) + " / " + Fmt(At(it, {"rotation_error_deg", "max"})));
    row("translation error mean/max [mm]", Fmt(At(it, {"translation_error_mm", "mean"})) + " / " + Fmt(At(it, {"translation_error_mm", "max"})));
    row("  at the camera origin mean/max [mm]", Fmt(At(it, {"translation_error_camera_origin_mm", "mean"})) + " / " +
                                                 Fmt(At(it, {"translation_error_camera_origin_mm", "max"})));
    row("ADD / ADD-S mean [mm]", Fmt(At(it, {"add_mm", "mean"})) + " / " + Fmt(At(it, {"adds_mm", "mean"})));
    row("ADD / ADD-S recall (< 0.1 diameter)", Fmt(At(it, {"add_recall"}), 3) + " / " + Fmt(At(it, {"adds_recall"}), 3));
    row("ADD / ADD-S AUC (0-100 mm)", Fmt(At(it, {"add_auc"}), 3) + " / " + Fmt(At(it, {"adds_auc"}), 3));
    if (it.contains("robot") && it["robot"].is_object()) {
      const Json& r = it["robot"];
      const bool deg = r.contains("range_error_deg") && !r["range_error_deg"].is_null();
      row("robot joint (correct type)", Fmt(At(r, {"joint_type"})) + " (" + Fmt(At(r, {"joint_type_correct"})) + ")");
      row("robot axis error [deg] / line [mm]", Fmt(At(r, {"axis_error_deg"})) + " / " + Fmt(At(r, {"axis_line_distance_mm"})));
      row(deg ? "robot range error [deg]" : "robot range error [mm]", Fmt(At(r, {deg ? "range_error_deg" : "range_error_mm"})));
      row("robot handle pos [mm] / axis [deg]", Fmt(At(r, {"handle_position_error_mm"})) + " / " + Fmt(At(r, {"handle_axis_error_deg"})));
      row("robot handle radius error [mm]", Fmt(At(r, {"handle_radius_error_mm"})));
    }
  }
  row("false interactions", Fmt(At(m, {"false_interactions"})));
  row("actor IoU", Fmt(At(m, {"actor_iou"}), 3));
  for (const char* c : {"all", "actor", "background", "object"})
    row(std::string("EPE ") + c + " mean/median/p90 [mm]",
        Fmt(At(m, {"tracking_epe_mm", c, "mean"})) + " / " + Fmt(At(m, {"tracking_epe_mm", c, "median"})) + " / " +
            Fmt(At(m, {"tracking_epe_mm", c, "p90"})));
  row("runtime total [s] / fps", Fmt(At(m, {"runtime_s", "total"})) + " / " + Fmt(At(m, {"fps"})));
  row("peak RSS [MB] / threads", Fmt(At(m, {"peak_rss_mb"}), 0) + " / " + Fmt(At(m, {"threads"})));
  return s.str();
}

}  // namespace cmx
