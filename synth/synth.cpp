#include "synth/synth.h"

#include <omp.h>

#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/check.h"
#include "core/fs.h"
#include "core/image_io.h"
#include "core/log.h"
#include "core/scene_flow.h"
#include "core/sequence.h"
#include "core/trajectory_io.h"
#include "core/threads.h"
#include "synth/noise.h"
#include "synth/raycaster.h"

namespace cmx::synth {

std::string PartPosesPath(const std::string& groundtruth, int id, const std::string& name) {
  std::string safe = name;
  for (char& c : safe)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-') c = '_';
  return groundtruth + "/poses/part_" + std::to_string(id) + "_" + safe + ".txt";
}

void SynthOptions::Check() const {
  CheckThreadCount("threads", threads, 0);
  if (scene_flow_pairs.size() % 2 != 0)
    throw std::invalid_argument("scene_flow_pairs must hold pairs of frames a,b,... (got " +
                                std::to_string(scene_flow_pairs.size()) + " values)");
  for (size_t k = 0; k < scene_flow_pairs.size(); k += 2) {
    if (scene_flow_pairs[k] < 0 || scene_flow_pairs[k + 1] < 0)
      throw std::invalid_argument("scene_flow_pairs: frames must be >= 0 (got " + std::to_string(scene_flow_pairs[k]) + "," +
                                  std::to_string(scene_flow_pairs[k + 1]) + ")");
    if (scene_flow_pairs[k] == scene_flow_pairs[k + 1])
      throw std::invalid_argument("scene_flow_pairs: a pair joins two different frames (got " +
                                  std::to_string(scene_flow_pairs[k]) + " twice)");
  }
}

Json LoadSceneFile(const std::string& path) {
  const Json j = ReadJsonFile(path);
  if (!j.is_object()) throw std::runtime_error(path + ": a scene file must be a JSON object");
  return j;
}

void ApplySceneOverride(Json& scene, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) throw std::invalid_argument("scene override '" + assignment + "' must look like field=value");
  const std::string path = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  Json* node = &scene;
  std::stringstream ps(path);
  std::string part;
  std::vector<std::string> parts;
  while (std::getline(ps, part, '.')) parts.push_back(part);
  for (size_t i = 0; i < parts.size(); ++i) {
    const std::string& key = parts[i];
    const bool last = i + 1 == parts.size();
    if (node->is_array()) {
      size_t idx = 0;
      try {
        idx = std::stoul(key);
      } catch (...) {
        throw std::invalid_argument("scene override '" + path + "': '" + key + "' must be an array index");
      }
      if (idx >= node->size()) throw std::invalid_argument("scene override '" + path + "': index " + key + " out of range");
      node = &(*node)[idx];
    } else {
      if (!node->is_object()) throw std::invalid_argument("scene override '" + path + "': '" + key + "' is inside a non-object");
      if (!last && !node->contains(key)) (*node)[key] = Json::object();
      node = &(*node)[key];
    }
  }
  // Parse like the current value; new fields: JSON literal, else a bare string.
  Json value;
  if (!node->is_null()) {
    if (node->is_array() && text.size() && text.front() == '[') {
      value = Json::parse(text, nullptr, false);
    } else {
      try {
        value = detail::ParseSetValue(text, *node);
      } catch (const std::exception& e) {
        throw std::invalid_argument("scene override '" + path + "': " + e.what());
      }
    }
    if (node->is_array() && value.is_array() && !node->empty() && node->front().is_number()) {
      for (auto& x : value)
        if (x.is_string()) x = Json::parse(x.get<std::string>(), nullptr, false);
    }
  } else {
    value = Json::parse(text, nullptr, false);
    if (value.is_discarded() && text.find(',') != std::string::npos) value = Json::parse("[" + text + "]", nullptr, false);
    if (value.is_discarded()) value = text;
  }
  if (value.is_discarded()) throw std::invalid_argument("scene override '" + path + "': cannot parse '" + text + "'");
  *node = value;
}

namespace {

// The true scene flow from frame a to frame b of `m` at every pixel of frame a's exact depth
// and labels (-inf where nothing was hit).
SceneFlow TrueSceneFlow(const SceneModel& m, const DepthImage& depth, const LabelImage& labels, int a, int b) {
  SceneFlow flow;
  flow.Resize(depth.width, depth.height);
  const Eigen::Isometry3d T_cam_world = m.T_world_cam.inverse();
  std::vector<Eigen::Isometry3d> motion(m.parts.size());  // camera frame, frame a -> b
  for (size_t k = 0; k < m.parts.size(); ++k)
    motion[k] = T_cam_world * m.T_world_part[b][k] * m.T_world_part[a][k].inverse() * m.T_world_cam;
  const Camera& c = m.camera;
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u) {
      const float z = *depth.at(u, v);
      const int label = *labels.at(u, v);
      if (!(z > 0) || label < 1 || label > static_cast<int>(m.parts.size())) continue;
      const Eigen::Vector3d p((u - c.cx) / c.fx * z, (v - c.cy) / c.fy * z, z);
      flow.Set(u, v, (motion[label - 1] * p - p).cast<float>());
    }
  return flow;
}


Json Pose16(const Eigen::Isometry3d& T) {
  Json a = Json::array();
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(M(r, c));
  return a;
}
Json Vec3Json(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

std::string FrameName(int i) {
  char b[16];
  std::snprintf(b, sizeof b, "%06d", i);
  return b;
}

void WriteGroundTruthJson(const SceneModel& m, const std::string& gt) {
  Json parts = Json::object();
  parts["scene"] = m.name;
  parts["frames"] = m.frames;
  parts["fps"] = m.fps;
  parts["timestamps"] = m.timestamps;
  Json list = Json::array();
  for (size_t k = 0; k < m.parts.size(); ++k) {
    Json p = Json::object();
    p["id"] = m.parts[k].id;
    p["name"] = m.parts[k].name;
    p["role"] = m.parts[k].role;
    p["object"] = m.parts[k].object;
    Json poses = Json::array();
    for (int i = 0; i < m.frames; ++i) poses.push_back(Pose16(m.T_world_part[i][k]));
    p["T_world_part"] = std::move(poses);
    list.push_back(std::move(p));
  }
  parts["parts"] = std::move(list);
  WriteJsonFile(gt + "/parts.json", parts);
  // The same poses as TUM trajectories of each part in the camera frame (evo reads them).
  std::filesystem::create_directories(gt + "/poses");
  const Eigen::Isometry3d T_cam_world = m.T_world_cam.inverse();
  for (size_t k = 0; k < m.parts.size(); ++k) {
    std::vector<StampedPose> track(static_cast<size_t>(m.frames));
    for (int i = 0; i < m.frames; ++i) track[static_cast<size_t>(i)] = {m.timestamps[i], T_cam_world * m.T_world_part[i][k]};
    WriteTumTrajectory(PartPosesPath(gt, m.parts[k].id, m.parts[k].name), track);
  }

  Json inter = Json::object();
  inter["contact_threshold"] = m.contact_threshold;
  Json il = Json::array();
  for (const auto& it : m.interactions) {
    Json j = Json::object();
    j["object"] = it.object;
    j["moved_part_ids"] = it.moved_part_ids;
    j["handle_part_ids"] = it.handle_part_ids;
    j["hand_part_id"] = it.hand_part_id;
    j["onset_frame"] = it.onset_frame;
    j["offset_frame"] = it.offset_frame;
    j["onset_time"] = m.timestamps[it.onset_frame];
    j["offset_time"] = m.timestamps[it.offset_frame];
    Json cps = Json::array();
    for (int i = it.onset_frame; i <= it.offset_frame; ++i) cps.push_back(Vec3Json(it.contact_points[i]));
    j["contact_points_world"] = std::move(cps);
    j["hand_handle_distance"] = it.hand_distance;
    Json joint = Json::object();
    joint["type"] = it.joint.type;
    joint["axis"] = Vec3Json(it.joint.axis);
    joint["pivot"] = Vec3Json(it.joint.pivot);
    joint["range"] = Json::array({it.joint.lo, it.joint.hi});
    j["joint"] = std::move(joint);
    il.push_back(std::move(j));
  }
  inter["interactions"] = std::move(il);
  WriteJsonFile(gt + "/interactions.json", inter);

  Json cam = Json::object();
  cam["width"] = m.camera.width;
  cam["height"] = m.camera.height;
  cam["fx"] = m.camera.fx;
  cam["fy"] = m.camera.fy;
  cam["cx"] = m.camera.cx;
  cam["cy"] = m.camera.cy;
  cam["depth_scale"] = m.camera.depth_scale;
  cam["T_world_cam"] = Pose16(m.T_world_cam);
  WriteJsonFile(gt + "/camera.json", cam);
  WriteJsonFile(gt + "/scene.json", m.effective);
}

}  // namespace

SynthSummary SynthesizeScene(const Json& scene, const std::string& out_dir, int threads, const std::string& source,
                             const SynthOptions& options, bool force) {
  Stopwatch total;
  if (threads < 1) throw std::invalid_argument("SynthesizeScene: threads must be >= 1 (got " + std::to_string(threads) + ")");
  options.Check();
  const SceneModel m = BuildScene(scene, source);
  for (int f : options.scene_flow_pairs)
    if (f >= m.frames)
      throw std::invalid_argument("synth.scene_flow_pairs: frame " + std::to_string(f) + " is beyond the scene's " +
                                  std::to_string(m.frames) + " frames");
  LogVerbose(source + ": " + std::to_string(m.parts.size()) + " parts, " + std::to_string(m.frames) + " frames, max step " +
             std::to_string(m.max_step_m * 1000) + " mm/frame, start clearance " + std::to_string(m.start_clearance_m * 1000) + " mm");
  const RayCaster caster(m);
  // The scene file is an input: the output may not be, contain or lie inside it.
  const std::vector<std::string> inputs = PathExists(source) ? std::vector<std::string>{source} : std::vector<std::string>{};
  RgbdSequenceWriter writer(out_dir, m.camera, {"sequence", inputs, {}, force});
  const std::string gt = writer.staging_folder() + "/groundtruth";
  if (options.groundtruth) {
    std::filesystem::create_directories(gt + "/labels");
    std::filesystem::create_directories(gt + "/depth");
    if (options.scene_flow || !options.scene_flow_pairs.empty()) std::filesystem::create_directories(gt + "/scene_flow");
  }
  const bool with_flow = options.groundtruth && options.scene_flow;
  std::shared_ptr<LabelImage> prev_labels;  // frame i - 1's truth, for the scene flow to frame i
  std::shared_ptr<DepthImage> prev_exact;
  SynthSummary summary;
  Progress progress("synth", m.frames);
  // Files of frame i are written in the background while frame i + 1 renders (one writer task
  // at a time, so the writer sees the frames in order).
  std::future<void> pending;
  for (int i = 0; i < m.frames; ++i) {
    Stopwatch sw;
    FrameRender r = caster.Render(i, threads);
    if (i == 0) {
      long actor = 0;
      for (uint16_t l : r.labels.data)
        if (l > 0 && m.parts[l - 1].role == "actor") ++actor;
      if (actor < static_cast<long>(r.labels.data.size() / 500))
        throw std::invalid_argument(source + ": the actor is not visible at frame 0 (" + std::to_string(actor) +
                                    " pixels): move actor.start, actor.shoulder or the camera");
    }
    auto f = std::make_shared<RgbdFrame>();
    f->index = i;
    f->timestamp = m.timestamps[i];
    if (m.noise == "kinect") {
      f->depth = ApplyKinectDepthNoise(r.depth, r.cos_incidence, m.camera, m.seed, i, threads);
      f->color = std::move(r.color);
      ApplyColorNoise(f->color, m.seed, i, threads, KinectNoiseModel{}.color_sigma);
    } else {
      f->depth = r.depth;
      f->color = std::move(r.color);
    }
    summary.render_seconds += sw.seconds();
    if (pending.valid()) pending.get();
    auto labels = std::make_shared<LabelImage>(std::move(r.labels));
    auto exact = std::make_shared<DepthImage>(std::move(r.depth));
    const bool with_gt = options.groundtruth;
    pending = std::async(std::launch::async, [&writer, &m, f, labels, exact, prev_labels, prev_exact, with_gt, with_flow, gt, i] {
      writer.Write(*f);
      if (with_gt) {
        WriteUint16Png(gt + "/labels/" + FrameName(i) + ".png", *labels);
        WriteFloatExr(gt + "/depth/" + FrameName(i) + ".exr", *exact);
      }
      if (with_flow && i > 0)
        WriteSceneFlow(gt + "/scene_flow/" + FrameName(i - 1) + ".sflow", TrueSceneFlow(m, *prev_exact, *prev_labels, i - 1, i));
    });
    prev_labels = labels;
    prev_exact = exact;
    progress.Step(i + 1);
  }
  if (pending.valid()) pending.get();
  // Flow between chosen frames, from frame a's truth as written above.
  for (size_t k = 0; options.groundtruth && k < options.scene_flow_pairs.size(); k += 2) {
    const int a = options.scene_flow_pairs[k], b = options.scene_flow_pairs[k + 1];
    const ExpectedSize size{m.camera.width, m.camera.height};
    WriteSceneFlow(gt + "/scene_flow/" + FrameName(a) + "_" + FrameName(b) + ".sflow",
                   TrueSceneFlow(m, ReadFloatExr(gt + "/depth/" + FrameName(a) + ".exr", size),
                                 ReadUint16Png(gt + "/labels/" + FrameName(a) + ".png", size), a, b));
  }
  if (options.groundtruth) WriteGroundTruthJson(m, gt);
  writer.Finish();
  progress.Finish();
  summary.frames = m.frames;
  summary.max_step_m = m.max_step_m;
  summary.start_clearance_m = m.start_clearance_m;
  for (const auto& it : m.interactions) summary.contacts.emplace_back(it.onset_frame, it.offset_frame);
  summary.seconds = total.seconds();
  return summary;
}

SynthSummary SynthesizeSceneFile(const std::string& path, const std::string& out_dir, int threads,
                                 const std::vector<std::string>& overrides, const SynthOptions& options) {
  Json scene = LoadSceneFile(path);
  for (const std::string& o : overrides) ApplySceneOverride(scene, o);
  return SynthesizeScene(scene, out_dir, threads, path, options);
}

}  // namespace cmx::synth
