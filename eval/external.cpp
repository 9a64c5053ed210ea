#include "eval/external.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "core/fs.h"
#include "core/json_read.h"
#include "core/npy.h"
#include "core/scene_flow.h"
#include "core/trajectory_io.h"
#include "eval/ground_truth.h"
#include "eval/metrics.h"

namespace cmx {
namespace {

[[noreturn]] void Fail(const std::string& file, const std::string& what) { throw std::runtime_error(file + ": " + what); }

const char* const kPoses = "poses.json";
const char* const kTracks = "tracks.json";
const char* const kContacts = "contacts.json";
const char* const kSceneFlow = "scene_flow";  // a folder of NNNNNN.sflow

// The part whose motion an estimate named `name` is scored against: the first moved part of the
// interaction with that object, else the part of that name; null when neither exists.
const GtPart* PartNamed(const GroundTruth& gt, const std::string& name) {
  for (const GtInteraction& it : gt.interactions)
    if (it.object == name && !it.moved_part_ids.empty()) return gt.FindPart(it.moved_part_ids.front());
  for (const GtPart& p : gt.parts)
    if (p.name == name) return &p;
  return nullptr;
}

// poses.json: {"frame": "camera" | "world", "motion": "absolute" | "relative",
// "objects": {name: TUM file}}. Per object the motion from its first pose's frame r to each
// later frame t, T(t) T(r)^-1 (the same for absolute poses and for motions since r), in the
// camera frame, against the part's true motion.
Json ScorePoses(const GroundTruth& gt, const std::string& folder, const EvalOptions& o, Json* not_scored) {
  const std::string file = folder + "/" + kPoses;
  const Json j = ReadJsonFile(file);
  const std::string frame = JsonStringOr(j, "frame", "", file);
  const std::string motion = JsonStringOr(j, "motion", "", file);
  if (frame != "camera" && frame != "world") Fail(file, "\"frame\" must be \"camera\" or \"world\", got \"" + frame + "\"");
  if (motion != "absolute" && motion != "relative")
    Fail(file, "\"motion\" must be \"absolute\" or \"relative\", got \"" + motion + "\"");
  if (!j.contains("objects") || !j["objects"].is_object() || j["objects"].empty())
    Fail(file, "\"objects\" must map object names to TUM files");
  const Eigen::Isometry3d T_cam_world = gt.T_world_cam.inverse();
  Json out = Json::object();
  for (const auto& [name, value] : j["objects"].items()) {
    const std::string tum = folder + "/" + JsonString(value, file, "objects." + name);
    const GtPart* part = PartNamed(gt, name);
    if (!part) {
      (*not_scored)["poses." + name] = "no object or part of that name in " + gt.folder;
      continue;
    }
    const auto poses = PosesByFrame(ReadTumTrajectory(tum), tum, gt.timestamps, o.timestamp_tolerance);
    if (poses.size() < 2) {
      (*not_scored)["poses." + name] = "fewer than 2 poses in " + tum;
      continue;
    }
    const int r = poses.front().first;
    const Eigen::Isometry3d T_r_inv = poses.front().second.inverse();
    // The part's own origin at frame r, in the camera frame: where the translation error is taken.
    const Eigen::Vector3d origin = (T_cam_world * part->T_world_part[static_cast<size_t>(r)]).translation();
    std::vector<double> rot, tra, tra_cam;
    for (size_t k = 1; k < poses.size(); ++k) {
      const int t = poses[k].first;
      Eigen::Isometry3d est = poses[k].second * T_r_inv;
      if (frame == "world") est = T_cam_world * est * gt.T_world_cam;
      const Eigen::Isometry3d truth = gt.PartMotionCam(*part, r, t);
      rot.push_back(RotationErrorDeg(est.linear(), truth.linear()));
      tra.push_back(PointTranslationErrorMm(est, truth, origin));
      tra_cam.push_back(TranslationErrorMm(est, truth));
    }
    out[name] = {{"part", part->name},
                 {"reference_frame", r},
                 {"frames_scored", static_cast<int>(rot.size())},
                 {"rotation_error_deg", StatsJson(Summarize(rot))},
                 {"translation_error_mm", StatsJson(Summarize(tra))},
                 {"translation_error_camera_origin_mm", StatsJson(Summarize(tra_cam))}};
  }
  return out;
}

// tracks.json {"reference_frame": r, "first_frame": f0}, tracks_pixels.npy [N, 2] (u, v) at frame
// r, tracks.npy float32 [F, N, 3]: point n at frame f0 + f in the camera frame [m] (NaN: none).
Json ScoreTracks(const GroundTruth& gt, const std::string& seq_dir, const std::string& folder) {
  const std::string file = folder + "/" + kTracks;
  const Json j = ReadJsonFile(file);
  const int r = static_cast<int>(JsonIntegerOr(j, "reference_frame", 0, 0, gt.frames - 1, file));
  const int f0 = static_cast<int>(JsonIntegerOr(j, "first_frame", r, 0, gt.frames - 1, file));
  const std::string pix_file = folder + "/tracks_pixels.npy", tracks_file = folder + "/tracks.npy";
  const NpyArray pix = ReadNpy(pix_file);
  const NpyArray tracks = ReadNpy(tracks_file);
  if (pix.shape.size() != 2 || pix.shape[1] != 2) Fail(pix_file, "shape must be [points, 2] (u, v)");
  const size_t n = pix.shape[0];
  if (tracks.dtype != "<f4" || tracks.shape.size() != 3 || tracks.shape[1] != n || tracks.shape[2] != 3)
    Fail(tracks_file, "must be float32 [frames, " + std::to_string(n) + ", 3] (the points of tracks_pixels.npy)");
  const size_t frames = tracks.shape[0];
  if (f0 + frames > static_cast<size_t>(gt.frames))
    Fail(tracks_file, std::to_string(frames) + " frames from frame " + std::to_string(f0) + " pass the sequence's " +
                          std::to_string(gt.frames));
  std::vector<Eigen::Vector2i> pixels(n);
  for (size_t i = 0; i < n; ++i) {
    const double u = pix.dtype == "<i4" ? pix.i32[2 * i] : pix.dtype == "<f4" ? pix.f32[2 * i] : pix.u8[2 * i];
    const double v = pix.dtype == "<i4" ? pix.i32[2 * i + 1] : pix.dtype == "<f4" ? pix.f32[2 * i + 1] : pix.u8[2 * i + 1];
    pixels[i] = Eigen::Vector2i(static_cast<int>(std::lround(u)), static_cast<int>(std::lround(v)));
  }
  const ModelPointTruth truth = ComputeModelPointTruth(gt, pixels, seq_dir, r);
  std::vector<double> all;
  std::vector<std::vector<double>> by_role(3);
  const char* roles[3] = {"actor", "object", "static"};
  size_t invalid = 0, missing = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!truth.valid(i)) {
      ++invalid;
      continue;
    }
    const std::string& role = gt.parts[static_cast<size_t>(truth.part_index[i])].role;
    const int ri = role == "actor" ? 0 : role == "object" ? 1 : 2;
    for (size_t f = 0; f < frames; ++f) {
      const float* p = &tracks.f32[(f * n + i) * 3];
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
        ++missing;
        continue;
      }
      const double e = 1000.0 * (Eigen::Vector3d(p[0], p[1], p[2]) - TruePointCam(gt, truth, i, f0 + static_cast<int>(f))).norm();
      all.push_back(e);
      by_role[ri].push_back(e);
    }
  }
  auto fraction_below = [&](double mm) {
    return all.empty() ? Json(nullptr) : Json(static_cast<double>(std::count_if(all.begin(), all.end(), [mm](double e) { return e < mm; })) / all.size());
  };
  Json out = {{"points", static_cast<int>(n)},
              {"points_without_truth", static_cast<int>(invalid)},
              {"estimates_missing", static_cast<long long>(missing)},
              {"estimates_scored", static_cast<long long>(all.size())},
              {"reference_frame", r},
              {"first_frame", f0},
              {"frames", static_cast<int>(frames)},
              {"fraction_below_20mm", fraction_below(20.0)},
              {"fraction_below_50mm", fraction_below(50.0)}};
  out["epe_mm"] = StatsJson(Summarize(all), true, true);
  for (int k = 0; k < 3; ++k) out[std::string("epe_") + roles[k] + "_mm"] = StatsJson(Summarize(by_role[k]), true, true);
  return out;
}

// contacts.json {"interactions": [{"onset_frame": a, "offset_frame": b}, ...]}: intervals matched
// one to one with the true ones by overlap.
Json ScoreContacts(const GroundTruth& gt, const std::string& folder) {
  const std::string file = folder + "/" + kContacts;
  const Json j = ReadJsonFile(file);
  if (!j.contains("interactions") || !j["interactions"].is_array()) Fail(file, "\"interactions\" must be an array");
  std::vector<FrameInterval> detected, truth;
  int k = 0;
  for (const Json& it : j["interactions"]) {
    const std::string field = "interactions[" + std::to_string(k++) + "]";
    if (!it.is_object()) Fail(file, field + " must be an object");
    const int a = static_cast<int>(JsonInteger(it.value("onset_frame", Json()), 0, gt.frames - 1, file, field + ".onset_frame"));
    const int b = static_cast<int>(JsonInteger(it.value("offset_frame", Json()), a, gt.frames - 1, file, field + ".offset_frame"));
    detected.push_back({a, b});
  }
  for (const GtInteraction& it : gt.interactions) truth.push_back({it.onset_frame, it.offset_frame});
  const IntervalMatching match = MatchIntervals(truth, detected);
  Json list = Json::array();
  int found = 0;
  for (size_t t = 0; t < truth.size(); ++t) {
    Json m = {{"object", gt.interactions[t].object},
              {"true_onset_frame", truth[t].first},
              {"true_offset_frame", truth[t].last}};
    const int d = match.detected_of_true[t];
    m["detected"] = d >= 0;
    if (d >= 0) {
      ++found;
      const OnsetOffsetError e = IntervalError(truth[t], detected[static_cast<size_t>(d)]);
      m["onset_error_frames"] = e.onset_frames;
      m["offset_error_frames"] = e.offset_frames;
    } else {
      m["onset_error_frames"] = nullptr;
      m["offset_error_frames"] = nullptr;
    }
    list.push_back(m);
  }
  return {{"detected_interactions", found}, {"false_interactions", match.false_interactions}, {"interactions", list}};
}

// EXT/scene_flow/NNNNNN.sflow (frame N to N + 1) and AAAAAA_BBBBBB.sflow (frame A to B): the
// tool's scene flow against the file of the same name in SEQ/groundtruth/scene_flow/, at every
// pixel the truth has.
Json ScoreSceneFlow(const std::string& seq_dir, const std::string& folder, Json* not_scored) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(folder + "/" + kSceneFlow)) {
    const std::string name = e.path().filename().string();
    const bool next = name.size() == 12 && name.find_first_not_of("0123456789") == 6;  // NNNNNN.sflow: N -> N + 1
    const bool pair = name.size() == 19 && name.find_first_not_of("0123456789") == 6 && name[6] == '_' &&
                      name.find_first_not_of("0123456789", 7) == 13;  // AAAAAA_BBBBBB.sflow: A -> B
    if ((next || pair) && name.substr(name.size() - 6) == ".sflow") names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  std::vector<double> err;
  long long missing = 0;
  int frames = 0;
  for (const std::string& name : names) {
    const std::string est_file = folder + "/" + kSceneFlow + "/" + name;
    const std::string truth_file = seq_dir + "/groundtruth/scene_flow/" + name;
    if (!PathExists(truth_file)) {
      (*not_scored)[std::string(kSceneFlow) + "." + name] = "no " + truth_file + " (cmx synth --set synth.scene_flow=true writes it)";
      continue;
    }
    const SceneFlow truth = ReadSceneFlow(truth_file), est = ReadSceneFlow(est_file);
    if (est.width != truth.width || est.height != truth.height)
      Fail(est_file, std::to_string(est.width) + "x" + std::to_string(est.height) + ", the sequence's frames are " +
                         std::to_string(truth.width) + "x" + std::to_string(truth.height));
    ++frames;
    for (int v = 0; v < truth.height; ++v)
      for (int u = 0; u < truth.width; ++u) {
        if (!truth.Valid(u, v)) continue;
        if (!est.Valid(u, v)) {
          ++missing;
          continue;
        }
        err.push_back(1000.0 * (est.At(u, v) - truth.At(u, v)).cast<double>().norm());
      }
  }
  if (frames == 0) return Json();
  auto below = [&](double mm) {
    return err.empty() ? Json(nullptr) : Json(static_cast<double>(std::count_if(err.begin(), err.end(), [mm](double e) { return e < mm; })) / err.size());
  };
  Json out = {{"frames", frames},
              {"pixels_scored", static_cast<long long>(err.size())},
              {"pixels_missing", missing},
              {"fraction_below_20mm", below(20.0)},
              {"fraction_below_50mm", below(50.0)}};
  out["epe_mm"] = StatsJson(Summarize(err), true, true);
  return out;
}

}  // namespace

bool HasExternalResults(const std::string& folder) {
  for (const char* f : {kPoses, kTracks, kContacts})
    if (PathExists(folder + "/" + f)) return true;
  return IsDirectory(folder + "/" + kSceneFlow);
}

Json EvaluateExternal(const std::string& seq_dir, const std::string& folder, const EvalOptions& options) {
  options.Check();
  if (!HasExternalResults(folder))
    Fail(folder, std::string("holds no result to score: a cmx run (result.json) or another tool's ") + kPoses + ", " +
                     kTracks + ", " + kContacts + " or " + kSceneFlow + "/ (docs/formats.md, results of other tools)");
  const GroundTruth gt = LoadGroundTruth(seq_dir);
  Json m = Json::object();
  Json scored = Json::array(), not_scored = Json::object();
  m["sequence"] = seq_dir;
  if (PathExists(folder + "/" + kPoses)) {
    m["poses"] = ScorePoses(gt, folder, options, &not_scored);
    if (!m["poses"].empty()) scored.push_back("poses");
  } else {
    not_scored["poses"] = std::string("no ") + kPoses;
  }
  if (PathExists(folder + "/" + kTracks)) {
    m["tracks"] = ScoreTracks(gt, seq_dir, folder);
    scored.push_back("tracks");
  } else {
    not_scored["tracks"] = std::string("no ") + kTracks;
  }
  if (PathExists(folder + "/" + kContacts)) {
    m["contacts"] = ScoreContacts(gt, folder);
    scored.push_back("contacts");
  } else {
    not_scored["contacts"] = std::string("no ") + kContacts;
  }
  if (IsDirectory(folder + "/" + kSceneFlow)) {
    const Json flow = ScoreSceneFlow(seq_dir, folder, &not_scored);
    if (!flow.is_null()) {
      m["scene_flow"] = flow;
      scored.push_back("scene_flow");
    }
  } else {
    not_scored["scene_flow"] = std::string("no ") + kSceneFlow + "/";
  }
  m["scored"] = scored;
  m["not_scored"] = not_scored;
  return m;
}

std::string FormatExternalMetrics(const Json& m) {
  std::ostringstream s;
  auto num = [](const Json& v) {
    if (!v.is_number()) return std::string("-");
    std::ostringstream t;
    t.setf(std::ios::fixed);
    t.precision(2);
    t << v.get<double>();
    return t.str();
  };
  if (m.contains("poses"))
    for (const auto& [name, p] : m["poses"].items())
      s << "poses " << name << ": rotation " << num(p["rotation_error_deg"]["median"]) << " deg, translation "
        << num(p["translation_error_mm"]["median"]) << " mm (medians over " << p["frames_scored"].get<int>() << " frames)\n";
  if (m.contains("tracks"))
    s << "tracks: EPE median " << num(m["tracks"]["epe_mm"]["median"]) << " mm, mean " << num(m["tracks"]["epe_mm"]["mean"])
      << " mm, below 20 mm " << num(m["tracks"]["fraction_below_20mm"]) << "\n";
  if (m.contains("contacts")) {
    const Json& c = m["contacts"];
    s << "contacts: " << c["detected_interactions"].get<int>() << " of " << c["interactions"].size() << " found, "
      << c["false_interactions"].get<int>() << " false";
    for (const Json& it : c["interactions"])
      if (it["detected"].get<bool>())
        s << "; " << it["object"].get<std::string>() << " onset " << it["onset_error_frames"].get<int>() << ", offset "
          << it["offset_error_frames"].get<int>();
    s << "\n";
  }
  if (m.contains("scene_flow"))
    s << "scene flow: EPE median " << num(m["scene_flow"]["epe_mm"]["median"]) << " mm, mean "
      << num(m["scene_flow"]["epe_mm"]["mean"]) << " mm over " << m["scene_flow"]["frames"].get<int>() << " frames\n";
  for (const auto& [what, why] : m["not_scored"].items()) s << "not scored: " << what << " (" << why.get<std::string>() << ")\n";
  return s.str();
}

}  // namespace cmx
