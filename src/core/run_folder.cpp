#include "core/run_folder.h"

#include <limits>
#include <stdexcept>
#include <utility>

#include "core/fs.h"
#include "core/json_read.h"
#include "core/npy.h"
#include "core/ply.h"

namespace cmx {

namespace run_file {
std::string Contact(int k) { return "contact_" + std::to_string(k) + ".txt"; }
std::string ObjectPoses(int k) { return "object_" + std::to_string(k) + "_poses.txt"; }
std::string ObjectCluster(int k) { return "object_" + std::to_string(k) + "_cluster.npy"; }
std::string Numbered(std::string pattern, int k) {
  const std::string key = "{K}";
  for (size_t p; (p = pattern.find(key)) != std::string::npos;) pattern.replace(p, key.size(), std::to_string(k));
  return pattern;
}
}  // namespace run_file

namespace {

[[noreturn]] void Fail(const std::string& file, const std::string& what) { throw std::runtime_error(file + ": " + what); }

std::string Required(const std::string& dir, const std::string& name) {
  const std::string path = RunFilePath(dir, name);
  if (!PathExists(path)) Fail(path, "missing (a run folder holds it: docs/formats.md, RUN/)");
  return path;
}


}  // namespace

std::string RunFilePath(const std::string& dir, const std::string& name) {
  return !name.empty() && name[0] == '/' ? name : dir + "/" + name;
}

void WriteRunFolderFiles(const std::string& dir, const RunFolder& run, const PointTrajectories* trajectories) {
  WritePly(dir + "/" + run_file::kModel, run.model, &run.labels, run.first_rows.empty() ? nullptr : &run.first_rows);
  {
    const PointTrajectories& t = trajectories ? *trajectories : run.trajectories;
    static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "positions are written as packed floats");
    WriteNpyFloat32(dir + "/" + run_file::kTrajectories, t.positions.empty() ? nullptr : t.positions.front().data(),
                    3 * t.positions.size(), {static_cast<size_t>(t.frames), static_cast<size_t>(t.points), size_t(3)});
  }
  WriteNpyUint8(dir + "/" + run_file::kLabels, run.labels, {run.labels.size()});
  for (const RunInteraction& it : run.interactions) {
    WriteTumTrajectory(dir + "/" + run_file::Contact(it.number), it.contact);
    WriteTumTrajectory(dir + "/" + run_file::ObjectPoses(it.number), it.poses);
    if (!it.cluster.empty())
      WriteNpyUint8(dir + "/" + run_file::ObjectCluster(it.number), it.cluster, {it.cluster.size()});
  }
  WriteJsonFile(dir + "/" + run_file::kResult, run.result);
}

RunFolder ReadRunFolder(const std::string& dir, const std::string& cluster_pattern) {
  if (!IsDirectory(dir)) Fail(dir, "not a folder (expected a RUN/ written by cmx run)");
  RunFolder run;
  const std::string result_path = Required(dir, run_file::kResult);
  const std::string model_path = Required(dir, run_file::kModel);
  const std::string traj_path = Required(dir, run_file::kTrajectories);
  const std::string labels_path = Required(dir, run_file::kLabels);
  run.result = ReadJsonFile(result_path);
  const Json& result = run.result;
  if (!result.is_object()) Fail(result_path, "must be a JSON object");

  // The tracked frames: rows of trajectories.npy, sequence frames first_frame ...
  if (!result.contains("sequence") || !result["sequence"].is_object()) Fail(result_path, "missing object \"sequence\"");
  const Json& sj = result["sequence"];
  if (!sj.contains("frames")) Fail(result_path, "missing integer sequence.frames");
  const int F = static_cast<int>(JsonInteger(sj["frames"], 1, kMaxFrameCount, result_path, "sequence.frames"));
  run.first_frame = static_cast<int>(JsonIntegerOr(sj, "first_frame", 0, 0, kMaxFrameCount, result_path, "sequence"));
  run.sequence_frames = static_cast<int>(JsonIntegerOr(sj, "sequence_frames", -1, 1, kMaxFrameCount, result_path, "sequence"));
  if (sj.contains("timestamps")) {
    const Json& ts = sj["timestamps"];
    if (!ts.is_array() || static_cast<int>(ts.size()) != F)
      Fail(result_path, "sequence.timestamps must hold sequence.frames (" + std::to_string(F) + ") numbers");
    for (int i = 0; i < F; ++i)
      run.timestamps.push_back(JsonNumber(ts[static_cast<size_t>(i)], result_path, "sequence.timestamps[" + std::to_string(i) + "]"));
  }

  // The model and its per-point files.
  std::vector<uint8_t> ply_labels;
  run.model = ReadPly(model_path, &ply_labels, &run.first_rows);
  const size_t n = run.model.size();
  if (n == 0) Fail(model_path, "holds no points");
  if (run.model.pixels.size() != n) Fail(model_path, "lacks the per-point source pixel (u, v)");
  if (result.contains("model_points") && result["model_points"].is_number_integer()) {
    const int64_t stated = JsonInteger(result["model_points"], 0, std::numeric_limits<int>::max(), result_path, "model_points");
    if (stated != static_cast<int64_t>(n))
      Fail(model_path, "holds " + std::to_string(n) + " points but result.json says model_points = " + std::to_string(stated));
  }
  NpyArray labels = ReadNpy(labels_path);
  if (labels.dtype != "|u1" || labels.shape.size() != 1 || labels.shape[0] != n)
    Fail(labels_path, "must be uint8 [points] with points = " + std::to_string(n) + " (model.ply)");
  run.labels = std::move(labels.u8);
  {
    const NpyArray t = ReadNpy(traj_path);
    if (t.dtype != "<f4" || t.shape.size() != 3 || t.shape[0] != static_cast<size_t>(F) || t.shape[1] != n || t.shape[2] != 3)
      Fail(traj_path, "must be float32 [frames, points, 3] = [" + std::to_string(F) + ", " + std::to_string(n) +
                          ", 3] (sequence.frames, model.ply)");
    run.trajectories = PointTrajectories(F, static_cast<int>(n));
    for (size_t i = 0; i < run.trajectories.positions.size(); ++i) {
      const Eigen::Vector3f p(t.f32[3 * i], t.f32[3 * i + 1], t.f32[3 * i + 2]);
      if (!p.allFinite())
        Fail(traj_path, "non-finite position (frame " + std::to_string(i / n) + ", point " + std::to_string(i % n) + ")");
      run.trajectories.positions[i] = p;
    }
  }
  for (size_t i = 0; i < run.first_rows.size(); ++i)
    if (run.first_rows[i] < 0 || run.first_rows[i] >= F)
      Fail(model_path, "point " + std::to_string(i) + " has first_row " + std::to_string(run.first_rows[i]) +
                           " outside the trajectories' rows 0.." + std::to_string(F - 1));

  // The interactions.
  const Json ij = result.contains("interactions") ? result["interactions"] : Json::array();
  if (!ij.is_array()) Fail(result_path, "\"interactions\" must be an array");
  for (size_t k = 0; k < ij.size(); ++k) {
    RunInteraction it;
    it.number = static_cast<int>(k) + 1;
    const std::string where = "interactions[" + std::to_string(k) + "]";
    if (!ij[k].is_object() || !ij[k].contains("onset_frame") || !ij[k].contains("offset_frame"))
      Fail(result_path, where + " lacks onset_frame/offset_frame");
    it.onset_frame = static_cast<int>(JsonInteger(ij[k]["onset_frame"], 0, kMaxFrameCount, result_path, where + ".onset_frame"));
    it.offset_frame = static_cast<int>(JsonInteger(ij[k]["offset_frame"], 0, kMaxFrameCount, result_path, where + ".offset_frame"));
    it.label = static_cast<int>(JsonIntegerOr(ij[k], "label", it.number + 1, 2, 255, result_path, where));
    if (it.onset_frame > it.offset_frame || it.onset_frame < run.first_frame || it.offset_frame > run.last_frame())
      Fail(result_path, where + ": frames " + std::to_string(it.onset_frame) + ".." + std::to_string(it.offset_frame) +
                            " outside the run's frames " + std::to_string(run.first_frame) + ".." +
                            std::to_string(run.last_frame()));
    it.contact_file = JsonStringOr(ij[k], "contact_file", run_file::Contact(it.number), result_path, where);
    it.poses_file = JsonStringOr(ij[k], "poses_file", run_file::ObjectPoses(it.number), result_path, where);
    const std::string contact_path = RunFilePath(dir, it.contact_file), poses_path = RunFilePath(dir, it.poses_file);
    if ((it.has_contact = PathExists(contact_path))) it.contact = ReadTumTrajectory(contact_path);
    if ((it.has_poses = PathExists(poses_path))) it.poses = ReadTumTrajectory(poses_path);
    const std::string cluster_path = dir + "/" + run_file::Numbered(cluster_pattern, it.number);
    if (!cluster_pattern.empty() && PathExists(cluster_path)) {
      NpyArray c = ReadNpy(cluster_path);
      if (c.dtype != "|u1" || c.shape.size() != 1 || c.shape[0] != n)
        Fail(cluster_path, "must be a uint8 mask [" + std::to_string(n) + "] (model.ply)");
      it.cluster = std::move(c.u8);
    }
    run.interactions.push_back(std::move(it));
  }
  return run;
}

}  // namespace cmx
