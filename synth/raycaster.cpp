#include "synth/raycaster.h"

#include <embree3/rtcore.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>

namespace cmx::synth {

namespace {
void ThrowOnError(RTCDevice device, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE) throw std::runtime_error(std::string("Embree error ") + std::to_string(static_cast<int>(e)) + " in " + what);
}
}  // namespace

struct RayCaster::Impl {
  const SceneModel* model = nullptr;
  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  std::vector<RTCScene> part_scenes;
  std::vector<RTCGeometry> instances;
  mutable std::mutex mutex;  // Render() updates the shared top-level scene
  mutable int committed_frame = -1;

  void SetFrame(int frame) const {
    if (frame == committed_frame) return;
    const auto& poses = model->T_world_part.at(frame);
    for (size_t k = 0; k < instances.size(); ++k) {
      if (!instances[k]) continue;  // static part, in world coordinates already
      // 3x4 column-major world-from-part.
      float xfm[12];
      const Eigen::Matrix4f M = poses[k].matrix().cast<float>();
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 3; ++r) xfm[c * 3 + r] = M(r, c);
      rtcSetGeometryTransform(instances[k], 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
      rtcCommitGeometry(instances[k]);
    }
    rtcCommitScene(top);
    ThrowOnError(device, "rtcCommitScene");
    committed_frame = frame;
  }
};

RayCaster::RayCaster(const SceneModel& model) : impl_(std::make_unique<Impl>()) {
  impl_->model = &model;
  // One build thread: Embree's BVH then comes out the same on every run (ties between coplanar
  // triangles resolve identically); rays are traced by our own OpenMP threads.
  impl_->device = rtcNewDevice("threads=1");
  if (!impl_->device) throw std::runtime_error("Embree: rtcNewDevice failed");
  impl_->top = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->top, RTC_BUILD_QUALITY_MEDIUM);
  // Parts that never move are put into the top-level scene directly, in world coordinates
  // (no instance indirection for floor, walls and furniture: most pixels); moving parts are
  // instances of their own BVH, re-placed per frame. Either way the geometry id is the part index.
  auto fill = [](RTCGeometry g, const TriMesh& mesh, const Eigen::Isometry3d& T) {
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
    if (!vb || !ib) return false;
    const Eigen::Isometry3f Tf = T.cast<float>();
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      const Eigen::Vector3f p = Tf * mesh.vertices[i];
      for (int c = 0; c < 3; ++c) vb[3 * i + c] = p[c];
    }
    for (size_t i = 0; i < mesh.triangles.size(); ++i)
      for (int c = 0; c < 3; ++c) ib[3 * i + c] = static_cast<unsigned>(mesh.triangles[i][c]);
    return true;
  };
  impl_->instances.assign(model.parts.size(), nullptr);
  for (size_t k = 0; k < model.parts.size(); ++k) {
    const TriMesh& mesh = model.parts[k].mesh;
    bool moves = false;
    for (const auto& poses : model.T_world_part)
      if (!(poses[k].matrix() == model.T_world_part.front()[k].matrix())) moves = true;
    RTCGeometry g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!moves) {
      if (!fill(g, mesh, model.T_world_part.front()[k])) ThrowOnError(impl_->device, "rtcSetNewGeometryBuffer");
      rtcCommitGeometry(g);
      rtcAttachGeometryByID(impl_->top, g, static_cast<unsigned>(k));
      rtcReleaseGeometry(g);
      continue;
    }
    RTCScene s = rtcNewScene(impl_->device);
    if (!fill(g, mesh, Eigen::Isometry3d::Identity())) ThrowOnError(impl_->device, "rtcSetNewGeometryBuffer");
    rtcCommitGeometry(g);
    rtcAttachGeometry(s, g);
    rtcReleaseGeometry(g);
    rtcSetSceneBuildQuality(s, RTC_BUILD_QUALITY_HIGH);
    rtcCommitScene(s);
    RTCGeometry inst = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, s);
    rtcSetGeometryTimeStepCount(inst, 1);
    rtcAttachGeometryByID(impl_->top, inst, static_cast<unsigned>(k));
    impl_->part_scenes.push_back(s);
    impl_->instances[k] = inst;
  }
  ThrowOnError(impl_->device, "building the part scenes");
}

RayCaster::~RayCaster() {
  for (RTCGeometry g : impl_->instances)
    if (g) rtcReleaseGeometry(g);
  if (impl_->top) rtcReleaseScene(impl_->top);
  for (RTCScene s : impl_->part_scenes) rtcReleaseScene(s);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

FrameRender RayCaster::Render(int frame, int threads) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->SetFrame(frame);
  const SceneModel& m = *impl_->model;
  const Camera& cam = m.camera;
  const int W = cam.width, H = cam.height;
  FrameRender out;
  out.depth = DepthImage(W, H, 0.f);
  out.labels = LabelImage(W, H, 0);
  out.color = ColorImage(W, H, 0);
  out.cos_incidence = DepthImage(W, H, 0.f);
  const Eigen::Matrix3f R = m.T_world_cam.linear().cast<float>();
  const Eigen::Vector3f origin = m.T_world_cam.translation().cast<float>();
  const auto& poses = m.T_world_part[frame];
  std::vector<Eigen::Matrix3f> part_R(poses.size());
  for (size_t k = 0; k < poses.size(); ++k) part_R[k] = poses[k].linear().cast<float>();
  const Eigen::Vector3f light = m.light_dir;
  const float ambient = m.ambient;
  RTCScene top = impl_->top;

  // Shading of one hit (part k, triangle prim, barycentrics bu, bv) seen along world dir d.
  auto shade = [&](int u, int v, unsigned k, unsigned prim, float bu, float bv, float t, const Eigen::Vector3f& d) {
    const Part& part = m.parts[k];
    const Eigen::Vector3i& tri = part.mesh.triangles[prim];
    const float bw = 1.f - bu - bv;
    const auto& V = part.mesh.vertices;
    const auto& N = part.mesh.normals;
    const Eigen::Vector3f p_part = bw * V[tri[0]] + bu * V[tri[1]] + bv * V[tri[2]];
    Eigen::Vector3f n = part_R[k] * (bw * N[tri[0]] + bu * N[tri[1]] + bv * N[tri[2]]).normalized();
    Eigen::Vector3f ng = part_R[k] * (V[tri[1]] - V[tri[0]]).cross(V[tri[2]] - V[tri[0]]).normalized();
    const Eigen::Vector3f dn = d.normalized();
    if (ng.dot(dn) > 0) ng = -ng;
    if (n.dot(dn) > 0) n = -n;
    const float lambert = std::max(0.f, n.dot(light));
    const Eigen::Vector3f c = part.material.Albedo(p_part) * (ambient + (1 - ambient) * lambert);
    out.depth.at(u, v)[0] = t;
    out.labels.at(u, v)[0] = static_cast<uint16_t>(part.id);
    out.cos_incidence.at(u, v)[0] = std::max(1e-4f, -ng.dot(dn));
    for (int ch = 0; ch < 3; ++ch) out.color.at(u, v)[ch] = static_cast<uint8_t>(std::lround(255.f * std::clamp(c[ch], 0.f, 1.f)));
  };

  // 4x4 pixel tiles traced as one packet of 16 coherent primary rays; tile rows in parallel.
  const int tiles_x = (W + 3) / 4, tiles_y = (H + 3) / 4;
#pragma omp parallel for schedule(static) num_threads(std::max(1, threads))
  for (int ty = 0; ty < tiles_y; ++ty) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[16];
    Eigen::Vector3f dirs[16];
    for (int tx = 0; tx < tiles_x; ++tx) {
      for (int i = 0; i < 16; ++i) {
        const int u = tx * 4 + (i & 3), v = ty * 4 + (i >> 2);
        valid[i] = (u < W && v < H) ? -1 : 0;
        // Camera-frame direction with z = 1, so the hit distance t is the z depth.
        const Eigen::Vector3f dc(static_cast<float>((u - cam.cx) / cam.fx), static_cast<float>((v - cam.cy) / cam.fy), 1.f);
        const Eigen::Vector3f d = R * dc;
        dirs[i] = d;
        rh.ray.org_x[i] = origin.x();
        rh.ray.org_y[i] = origin.y();
        rh.ray.org_z[i] = origin.z();
        rh.ray.dir_x[i] = d.x();
        rh.ray.dir_y[i] = d.y();
        rh.ray.dir_z[i] = d.z();
        rh.ray.tnear[i] = 0.f;
        rh.ray.tfar[i] = std::numeric_limits<float>::infinity();
        rh.ray.time[i] = 0.f;
        rh.ray.mask[i] = 0xFFFFFFFFu;
        rh.ray.id[i] = static_cast<unsigned>(i);
        rh.ray.flags[i] = 0;
        rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, top, &ctx, &rh);
      for (int i = 0; i < 16; ++i) {
        if (!valid[i] || rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
        const unsigned k = rh.hit.instID[0][i] != RTC_INVALID_GEOMETRY_ID ? rh.hit.instID[0][i] : rh.hit.geomID[i];
        shade(tx * 4 + (i & 3), ty * 4 + (i >> 2), k, rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i], rh.ray.tfar[i], dirs[i]);
      }
    }
  }
  return out;
}

}  // namespace cmx::synth
