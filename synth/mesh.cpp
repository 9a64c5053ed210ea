#include "synth/mesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace cmx::synth {
namespace {
constexpr float kPi = 3.14159265358979f;

void AddQuad(TriMesh& m, const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
             const Eigen::Vector3f& d) {
  const Eigen::Vector3f n = (b - a).cross(c - a).normalized();
  const int i = static_cast<int>(m.vertices.size());
  for (const auto* p : {&a, &b, &c, &d}) {
    m.vertices.push_back(*p);
    m.normals.push_back(n);
  }
  m.triangles.emplace_back(i, i + 1, i + 2);
  m.triangles.emplace_back(i, i + 2, i + 3);
}
}  // namespace

void TriMesh::Append(const TriMesh& other, const Eigen::Isometry3f& T) {
  const int base = static_cast<int>(vertices.size());
  for (size_t i = 0; i < other.vertices.size(); ++i) {
    vertices.push_back(T * other.vertices[i]);
    normals.push_back((T.linear() * other.normals[i]).normalized());
  }
  for (const auto& t : other.triangles) triangles.push_back(t + Eigen::Vector3i::Constant(base));
}

Eigen::AlignedBox3f TriMesh::Bounds() const {
  Eigen::AlignedBox3f b;
  for (const auto& v : vertices) b.extend(v);
  return b;
}

TriMesh MakeBoxMinMax(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  TriMesh m;
  const float x0 = lo.x(), y0 = lo.y(), z0 = lo.z(), x1 = hi.x(), y1 = hi.y(), z1 = hi.z();
  using V = Eigen::Vector3f;
  AddQuad(m, V(x0, y0, z0), V(x0, y1, z0), V(x1, y1, z0), V(x1, y0, z0));  // -z
  AddQuad(m, V(x0, y0, z1), V(x1, y0, z1), V(x1, y1, z1), V(x0, y1, z1));  // +z
  AddQuad(m, V(x0, y0, z0), V(x1, y0, z0), V(x1, y0, z1), V(x0, y0, z1));  // -y
  AddQuad(m, V(x0, y1, z0), V(x0, y1, z1), V(x1, y1, z1), V(x1, y1, z0));  // +y
  AddQuad(m, V(x0, y0, z0), V(x0, y0, z1), V(x0, y1, z1), V(x0, y1, z0));  // -x
  AddQuad(m, V(x1, y0, z0), V(x1, y1, z0), V(x1, y1, z1), V(x1, y0, z1));  // +x
  return m;
}

TriMesh MakeBox(const Eigen::Vector3f& size) { return MakeBoxMinMax(-0.5f * size, 0.5f * size); }

namespace {

// A flat disc of radius r at height z closing a surface of revolution about the z axis, facing
// -z (bottom) or +z; nothing when r <= 0.
void AddCap(float r, float z, bool bottom, int segments, TriMesh* m) {
  if (r <= 0) return;
  const Eigen::Vector3f n(0, 0, bottom ? -1.f : 1.f);
  const int c = static_cast<int>(m->vertices.size());
  m->vertices.emplace_back(0, 0, z);
  m->normals.push_back(n);
  for (int s = 0; s < segments; ++s) {
    const float a = 2 * kPi * s / segments;
    m->vertices.emplace_back(r * std::cos(a), r * std::sin(a), z);
    m->normals.push_back(n);
  }
  for (int s = 0; s < segments; ++s) {
    const int a = c + 1 + s, b = c + 1 + (s + 1) % segments;
    if (bottom)
      m->triangles.emplace_back(c, b, a);
    else
      m->triangles.emplace_back(c, a, b);
  }
}

}  // namespace

TriMesh MakeCylinder(float r0, float r1, float length, int segments, bool caps) {
  TriMesh m;
  // Side: smooth normals tilted by the taper.
  const float slope = (r0 - r1) / length;
  for (int ring = 0; ring < 2; ++ring) {
    const float r = ring == 0 ? r0 : r1, z = ring == 0 ? 0.f : length;
    for (int s = 0; s < segments; ++s) {
      const float a = 2 * kPi * s / segments;
      m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), z);
      m.normals.push_back(Eigen::Vector3f(std::cos(a), std::sin(a), slope).normalized());
    }
  }
  for (int s = 0; s < segments; ++s) {
    const int a = s, b = (s + 1) % segments;
    m.triangles.emplace_back(a, b, b + segments);
    m.triangles.emplace_back(a, b + segments, a + segments);
  }
  if (caps) {
    AddCap(r0, 0.f, true, segments, &m);
    AddCap(r1, length, false, segments, &m);
  }
  return m;
}

TriMesh MakeSphere(float radius, int segments) {
  TriMesh m;
  const int rings = std::max(3, segments / 2);
  for (int i = 0; i <= rings; ++i) {
    const float th = kPi * i / rings;
    for (int s = 0; s < segments; ++s) {
      const float ph = 2 * kPi * s / segments;
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      m.vertices.push_back(radius * n);
      m.normals.push_back(n);
    }
  }
  for (int i = 0; i < rings; ++i)
    for (int s = 0; s < segments; ++s) {
      const int a = i * segments + s, b = i * segments + (s + 1) % segments;
      const int c = a + segments, d = b + segments;
      if (i > 0) m.triangles.emplace_back(a, c, b);
      if (i < rings - 1) m.triangles.emplace_back(b, c, d);
    }
  return m;
}

TriMesh MakeRevolution(const std::vector<Eigen::Vector2f>& profile, int segments) {
  TriMesh m;
  const int n = static_cast<int>(profile.size());
  for (int i = 0; i < n; ++i) {
    // Profile normal from the neighbouring points (central difference).
    const Eigen::Vector2f d = profile[std::min(i + 1, n - 1)] - profile[std::max(i - 1, 0)];
    const Eigen::Vector2f pn = Eigen::Vector2f(d.y(), -d.x()).normalized();  // outward for bottom-to-top
    for (int s = 0; s < segments; ++s) {
      const float a = 2 * kPi * s / segments;
      m.vertices.emplace_back(profile[i].x() * std::cos(a), profile[i].x() * std::sin(a), profile[i].y());
      m.normals.push_back(Eigen::Vector3f(pn.x() * std::cos(a), pn.x() * std::sin(a), pn.y()).normalized());
    }
  }
  for (int i = 0; i + 1 < n; ++i)
    for (int s = 0; s < segments; ++s) {
      const int a = i * segments + s, b = i * segments + (s + 1) % segments;
      m.triangles.emplace_back(a, b, b + segments);
      m.triangles.emplace_back(a, b + segments, a + segments);
    }
  AddCap(profile.front().x(), profile.front().y(), true, segments, &m);
  AddCap(profile.back().x(), profile.back().y(), false, segments, &m);
  return m;
}

TriMesh MakeRod(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float radius, int segments, bool round_ends) {
  const Eigen::Vector3f d = b - a;
  const float len = d.norm();
  TriMesh rod = MakeCylinder(radius, radius, len, segments, !round_ends);
  const Eigen::Quaternionf q = Eigen::Quaternionf::FromTwoVectors(Eigen::Vector3f::UnitZ(), d / len);
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = a;
  TriMesh out;
  out.Append(rod, T);
  if (round_ends) {
    const TriMesh s = MakeSphere(radius, segments);
    out.Append(s, Eigen::Isometry3f(Eigen::Translation3f(a)));
    out.Append(s, Eigen::Isometry3f(Eigen::Translation3f(b)));
  }
  return out;
}

// ---- exact triangle-triangle distance (Ericson, Real-Time Collision Detection, 5.1.5/5.1.9)

namespace {
using V3 = Eigen::Vector3d;

V3 ClosestPointTriangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Closest points of segments p1q1 and p2q2.
double SegmentSegment(const V3& p1, const V3& q1, const V3& p2, const V3& q2, V3& c1, V3& c2) {
  const V3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s, t;
  const double eps = 1e-18;
  if (a <= eps && e <= eps) {
    s = t = 0;
  } else if (a <= eps) {
    s = 0;
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= eps) {
      t = 0;
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > eps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + d1 * s;
  c2 = p2 + d2 * t;
  return (c1 - c2).squaredNorm();
}

struct WorldTris {
  std::vector<std::array<V3, 3>> tri;
  std::vector<V3> center;
  std::vector<double> radius;
};

WorldTris Place(const TriMesh& m, const Eigen::Isometry3d& T) {
  WorldTris w;
  w.tri.reserve(m.triangles.size());
  for (const auto& t : m.triangles) {
    std::array<V3, 3> p;
    for (int k = 0; k < 3; ++k) p[k] = T * m.vertices[t[k]].cast<double>();
    const V3 c = (p[0] + p[1] + p[2]) / 3.0;
    double r = 0;
    for (int k = 0; k < 3; ++k) r = std::max(r, (p[k] - c).norm());
    w.tri.push_back(p);
    w.center.push_back(c);
    w.radius.push_back(r);
  }
  return w;
}
}  // namespace

MeshDistance MinDistance(const TriMesh& a, const Eigen::Isometry3d& T_a, const TriMesh& b, const Eigen::Isometry3d& T_b,
                         double cutoff) {
  MeshDistance out;
  if (std::isfinite(cutoff)) {
    Eigen::AlignedBox3d ba, bb;
    for (const auto& v : a.vertices) ba.extend(T_a * v.cast<double>());
    for (const auto& v : b.vertices) bb.extend(T_b * v.cast<double>());
    const double box = std::sqrt(ba.squaredExteriorDistance(bb));
    if (box > cutoff) {
      out.distance = box;
      out.exact = false;
      out.point_a = ba.center();
      out.point_b = bb.center();
      return out;
    }
  }
  const WorldTris A = Place(a, T_a), B = Place(b, T_b);
  // Start from the closest vertex pair (an upper bound), so the culling below is tight at once.
  double best2 = std::numeric_limits<double>::infinity();
  Eigen::AlignedBox3d box_b;
  for (const auto& tb : B.tri)
    for (const auto& q : tb) box_b.extend(q);
  for (const auto& ta : A.tri)
    for (const auto& tb : B.tri) {
      const double d2 = (ta[0] - tb[0]).squaredNorm();
      if (d2 < best2) {
        best2 = d2;
        out.point_a = ta[0];
        out.point_b = tb[0];
      }
    }
  for (size_t i = 0; i < A.tri.size(); ++i) {
    const double to_box = std::sqrt(box_b.squaredExteriorDistance(A.center[i])) - A.radius[i];
    if (to_box > 0 && to_box * to_box >= best2) continue;
    for (size_t j = 0; j < B.tri.size(); ++j) {
      // Bounding-sphere culling: skip pairs that cannot beat the current best.
      const double lower = (A.center[i] - B.center[j]).norm() - A.radius[i] - B.radius[j];
      if (lower > 0 && lower * lower >= best2) continue;
      const auto& ta = A.tri[i];
      const auto& tb = B.tri[j];
      auto consider = [&](const V3& pa, const V3& pb) {
        const double d2 = (pa - pb).squaredNorm();
        if (d2 < best2) {
          best2 = d2;
          out.point_a = pa;
          out.point_b = pb;
        }
      };
      for (int k = 0; k < 3; ++k) {
        consider(ta[k], ClosestPointTriangle(ta[k], tb[0], tb[1], tb[2]));
        consider(ClosestPointTriangle(tb[k], ta[0], ta[1], ta[2]), tb[k]);
      }
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) {
          V3 c1, c2;
          SegmentSegment(ta[k], ta[(k + 1) % 3], tb[l], tb[(l + 1) % 3], c1, c2);
          consider(c1, c2);
        }
    }
  }
  out.distance = std::sqrt(best2);
  return out;
}

bool ContactPatchCentre(const TriMesh& a, const Eigen::Isometry3d& T_a, const TriMesh& b, const Eigen::Isometry3d& T_b,
                        double limit, double spacing, Eigen::Vector3d* centre) {
  const WorldTris A = Place(a, T_a), B = Place(b, T_b);
  Eigen::AlignedBox3d box_b;
  for (const auto& tb : B.tri)
    for (const auto& q : tb) box_b.extend(q);
  const double limit2 = limit * limit;
  V3 sum = V3::Zero();
  double weight = 0;
  for (size_t i = 0; i < A.tri.size(); ++i) {
    if (std::sqrt(box_b.squaredExteriorDistance(A.center[i])) - A.radius[i] > limit) continue;
    const auto& t = A.tri[i];
    const V3 e1 = t[1] - t[0], e2 = t[2] - t[0];
    const double area = 0.5 * e1.cross(e2).norm();
    if (!(area > 0)) continue;
    const double longest = std::max({e1.norm(), e2.norm(), (t[2] - t[1]).norm()});
    const int n = std::max(1, static_cast<int>(std::ceil(longest / spacing)));
    const double w = area / (static_cast<double>(n) * n);
    // Triangles of b that some point of this one could be within the limit of (bounding spheres).
    std::vector<size_t> near;
    for (size_t j = 0; j < B.tri.size(); ++j)
      if ((A.center[i] - B.center[j]).norm() - A.radius[i] - B.radius[j] <= limit) near.push_back(j);
    if (near.empty()) continue;
    // The centroids of the triangle's n^2 congruent sub-triangles (n(n+1)/2 upright, the rest inverted).
    auto sample = [&](double u, double v) {
      const V3 p = t[0] + u * e1 + v * e2;
      if (box_b.squaredExteriorDistance(p) > limit2) return;
      double best2 = limit2;
      V3 q;
      bool found = false;
      for (size_t j : near) {
        const double lower = (p - B.center[j]).norm() - B.radius[j];
        if (lower > 0 && lower * lower > best2) continue;
        const V3 c = ClosestPointTriangle(p, B.tri[j][0], B.tri[j][1], B.tri[j][2]);
        const double d2 = (p - c).squaredNorm();
        if (d2 <= best2) {
          best2 = d2;
          q = c;
          found = true;
        }
      }
      if (!found) return;
      sum += w * 0.5 * (p + q);
      weight += w;
    };
    for (int r = 0; r < n; ++r)
      for (int c = 0; r + c < n; ++c) {
        sample((r + 1.0 / 3) / n, (c + 1.0 / 3) / n);
        if (r + c + 1 < n) sample((r + 2.0 / 3) / n, (c + 2.0 / 3) / n);
      }
  }
  if (!(weight > 0)) return false;
  *centre = sum / weight;
  return true;
}

}  // namespace cmx::synth
