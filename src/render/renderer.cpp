#include "render/renderer.h"

// OSMesa's header pulls GL/gl.h; both stay in this file.
#include <GL/osmesa.h>

#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

namespace cmx {

ViewCamera ViewCamera::LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up,
                              int width, int height, double fov_x_deg) {
  if (!(fov_x_deg > 0 && fov_x_deg < 180)) throw std::invalid_argument("fov_x_deg must be in (0, 180)");
  const Eigen::Vector3d forward = target - eye;
  if (!(forward.norm() > 0)) throw std::invalid_argument("LookAt: eye and target coincide");
  // View axes in the world: z forward, y down (= -up made orthogonal to z), x = y x z (right).
  const Eigen::Vector3d z = forward.normalized();
  Eigen::Vector3d y = -up - (-up).dot(z) * z;
  if (!(y.norm() > 1e-9)) throw std::invalid_argument("LookAt: up is parallel to the viewing direction");
  y.normalize();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d R_world_view;
  R_world_view << x, y, z;
  Eigen::Isometry3d T_world_view = Eigen::Isometry3d::Identity();
  T_world_view.linear() = R_world_view;
  T_world_view.translation() = eye;

  ViewCamera v;
  v.width = width;
  v.height = height;
  v.fx = v.fy = 0.5 * width / std::tan(0.5 * fov_x_deg * M_PI / 180.0);
  v.cx = 0.5 * (width - 1);
  v.cy = 0.5 * (height - 1);
  v.T_view_world = T_world_view.inverse();
  return v;
}

Eigen::Vector2d ViewCamera::Project(const Eigen::Vector3d& p_world) const {
  const Eigen::Vector3d p = T_view_world * p_world;
  return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
}

void ViewCamera::Check() const {
  auto bad = [](const std::string& what) { throw std::invalid_argument("render view: " + what); };
  if (width < 1 || height < 1 || width > 8192 || height > 8192) {
    std::ostringstream s;
    s << "image size must be in [1, 8192] (got " << width << " x " << height << ")";
    bad(s.str());
  }
  if (!(fx > 0 && fy > 0 && std::isfinite(fx) && std::isfinite(fy))) bad("focal lengths must be > 0");
  if (!(std::isfinite(cx) && std::isfinite(cy))) bad("principal point must be finite");
  if (!(near_m > 0 && far_m > near_m && std::isfinite(far_m))) bad("need 0 < near_m < far_m");
  if (!T_view_world.matrix().allFinite()) bad("pose must be finite");
}

DrawLayer DrawLayer::Points(std::vector<Eigen::Vector3f> v, std::vector<Rgb8> c, float size, bool depth_test) {
  DrawLayer l;
  l.kind = Kind::kPoints;
  l.vertices = std::move(v);
  l.colors = std::move(c);
  l.size = size;
  l.depth_test = depth_test;
  return l;
}

DrawLayer DrawLayer::Lines(std::vector<Eigen::Vector3f> v, std::vector<Rgb8> c, float width, bool depth_test) {
  DrawLayer l = Points(std::move(v), std::move(c), width, depth_test);
  l.kind = Kind::kLines;
  return l;
}

struct OffscreenRenderer::Impl {
  OSMesaContext context = nullptr;
  std::vector<uint8_t> buffer;  // RGBA, bottom row first (OSMesa's default)
};

OffscreenRenderer::OffscreenRenderer() : impl_(std::make_unique<Impl>()) {
  impl_->context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
  if (!impl_->context) throw std::runtime_error("OSMesa: cannot create an off-screen GL context (libOSMesa)");
}

OffscreenRenderer::~OffscreenRenderer() {
  if (impl_->context) OSMesaDestroyContext(impl_->context);
}

namespace {

// Projection of the CV-convention view frame straight to GL clip space. With window
// coordinates x_w = u + 0.5 and y_w = H - (v + 0.5) (GL pixel centres are at half integers,
// rows count from the bottom) and u = fx X/Z + cx, v = fy Y/Z + cy, w_clip = Z:
//   x_clip = (2 fx / W) X + ((2 cx + 1) / W - 1) Z
//   y_clip = -(2 fy / H) Y + (1 - (2 cy + 1) / H) Z
//   z_clip = (f + n) / (f - n) Z - 2 f n / (f - n)   (-1 at Z = n, +1 at Z = f)
Eigen::Matrix4d ClipFromView(const ViewCamera& v) {
  const double W = v.width, H = v.height, n = v.near_m, f = v.far_m;
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  P(0, 0) = 2 * v.fx / W;
  P(0, 2) = (2 * v.cx + 1) / W - 1;
  P(1, 1) = -2 * v.fy / H;
  P(1, 2) = 1 - (2 * v.cy + 1) / H;
  P(2, 2) = (f + n) / (f - n);
  P(2, 3) = -2 * f * n / (f - n);
  P(3, 2) = 1;
  return P;
}

}  // namespace

RenderedImage OffscreenRenderer::Render(const RenderScene& scene, const ViewCamera& view) {
  view.Check();
  for (size_t i = 0; i < scene.layers.size(); ++i) {
    const DrawLayer& l = scene.layers[i];
    if (l.colors.size() != 1 && l.colors.size() != l.vertices.size())
      throw std::invalid_argument("render layer " + std::to_string(i) + ": need 1 color or one per vertex (got " +
                                  std::to_string(l.colors.size()) + " for " + std::to_string(l.vertices.size()) + ")");
    if (!(l.size > 0 && l.size <= 64)) throw std::invalid_argument("render layer " + std::to_string(i) + ": size must be in (0, 64] px");
    if (l.kind == DrawLayer::Kind::kLines && l.vertices.size() % 2 != 0)
      throw std::invalid_argument("render layer " + std::to_string(i) + ": line vertices must come in pairs");
  }
  const int W = view.width, H = view.height;
  impl_->buffer.assign(static_cast<size_t>(W) * H * 4, 0);
  if (!OSMesaMakeCurrent(impl_->context, impl_->buffer.data(), GL_UNSIGNED_BYTE, W, H))
    throw std::runtime_error("OSMesa: cannot bind a " + std::to_string(W) + " x " + std::to_string(H) + " buffer");

  glViewport(0, 0, W, H);
  glDisable(GL_LIGHTING);
  glDisable(GL_BLEND);
  glDisable(GL_POINT_SMOOTH);
  glDisable(GL_LINE_SMOOTH);
  glDisable(GL_DITHER);
  glShadeModel(GL_FLAT);
  glClearColor(scene.background[0] / 255.0f, scene.background[1] / 255.0f, scene.background[2] / 255.0f, 0.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glDepthFunc(GL_LESS);

  // GL wants column-major matrices; Eigen's default storage is column-major.
  const Eigen::Matrix4d P = ClipFromView(view);
  const Eigen::Matrix4d M = view.T_view_world.matrix();
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(P.data());
  glMatrixMode(GL_MODELVIEW);
  glLoadMatrixd(M.data());

  glEnableClientState(GL_VERTEX_ARRAY);
  std::vector<Rgb8> line_colors;
  for (const DrawLayer& l : scene.layers) {
    if (l.vertices.empty()) continue;
    if (l.depth_test) glEnable(GL_DEPTH_TEST); else glDisable(GL_DEPTH_TEST);
    glVertexPointer(3, GL_FLOAT, sizeof(Eigen::Vector3f), l.vertices.data());
    if (l.colors.size() == 1) {
      glDisableClientState(GL_COLOR_ARRAY);
      glColor4ub(l.colors[0][0], l.colors[0][1], l.colors[0][2], 255);
    } else {
      glEnableClientState(GL_COLOR_ARRAY);
      glColorPointer(3, GL_UNSIGNED_BYTE, sizeof(Rgb8), l.colors.data());
    }
    if (l.kind == DrawLayer::Kind::kPoints) {
      glPointSize(l.size);
      glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(l.vertices.size()));
    } else {
      glLineWidth(l.size);
      glDrawArrays(GL_LINES, 0, static_cast<GLsizei>(l.vertices.size()));
    }
  }
  glDisableClientState(GL_COLOR_ARRAY);
  glDisableClientState(GL_VERTEX_ARRAY);
  glFinish();

  RenderedImage out;
  out.color = ColorImage(W, H);
  out.coverage = Image<uint8_t, 1>(W, H);
  for (int v = 0; v < H; ++v) {
    const uint8_t* src = &impl_->buffer[static_cast<size_t>(H - 1 - v) * W * 4];  // bottom-up
    uint8_t* dst = out.color.at(0, v);
    uint8_t* cov = out.coverage.at(0, v);
    for (int u = 0; u < W; ++u) {
      dst[3 * u + 0] = src[4 * u + 0];
      dst[3 * u + 1] = src[4 * u + 1];
      dst[3 * u + 2] = src[4 * u + 2];
      cov[u] = src[4 * u + 3] ? 255 : 0;
    }
  }
  return out;
}

}  // namespace cmx
