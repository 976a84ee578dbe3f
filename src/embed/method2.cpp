// Method 2: UVN offsets from the body surface (method2.h; paper §6, Jin et al.).
#include "embed/method2.h"

#include <Eigen/Geometry>
#include <cmath>

#include "body/closest_point.h"
#include "lbs.h"

namespace kdsm::embed {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 at(std::span<const float> a, size_t i) { return Vec3(a[3 * i], a[3 * i + 1], a[3 * i + 2]); }

// Area-weighted vertex normals of the mesh posed as v (#B×3), not normalised.
std::vector<Vec3> vertex_normals(const body::BodyMesh& mesh, std::span<const float> v) {
  std::vector<Vec3> n(v.size() / 3, Vec3::Zero());
  for (size_t f = 0; f < mesh.num_triangles(); ++f) {
    const uint32_t* t = &mesh.triangles[3 * f];
    const Vec3 c = (at(v, t[1]) - at(v, t[0])).cross(at(v, t[2]) - at(v, t[0]));
    for (int k = 0; k < 3; ++k) n[t[k]] += c;
  }
  return n;
}

// The frame's U direction on triangle t of the mesh posed as v, before it is made
// orthogonal to N: ∂x/∂u, the direction of increasing texture coordinate u, where the body
// has texture coordinates and they span the triangle; else the triangle's first edge.
Vec3 tangent_u(const body::BodyMesh& mesh, std::span<const float> v, const uint32_t* t) {
  const Vec3 e1 = at(v, t[1]) - at(v, t[0]), e2 = at(v, t[2]) - at(v, t[0]);
  if (mesh.texcoords.size() == 2 * mesh.num_vertices()) {
    const float* uv0 = &mesh.texcoords[2 * size_t(t[0])];
    const float* uv1 = &mesh.texcoords[2 * size_t(t[1])];
    const float* uv2 = &mesh.texcoords[2 * size_t(t[2])];
    const double du1 = double(uv1[0]) - uv0[0], dv1 = double(uv1[1]) - uv0[1];
    const double du2 = double(uv2[0]) - uv0[0], dv2 = double(uv2[1]) - uv0[1];
    const double det = du1 * dv2 - du2 * dv1;
    const double scale = std::abs(du1) + std::abs(dv1) + std::abs(du2) + std::abs(dv2);
    if (std::abs(det) > 1e-12 * scale * scale) return (dv2 * e1 - dv1 * e2) / det;
  }
  return e1;
}

// Anchor point and frame (columns U, V, N) of anchor p on the mesh posed as v.
void frame(const body::BodyMesh& mesh, std::span<const float> v, const std::vector<Vec3>& normals,
           const SurfaceAnchors& a, size_t p, Vec3* point, Eigen::Matrix3d* uvn) {
  const uint32_t* t = &mesh.triangles[3 * size_t(a.triangle[p])];
  const float* b = &a.bary[3 * p];
  *point = b[0] * at(v, t[0]) + b[1] * at(v, t[1]) + b[2] * at(v, t[2]);
  Vec3 n = b[0] * normals[t[0]].normalized() + b[1] * normals[t[1]].normalized() +
           b[2] * normals[t[2]].normalized();
  if (!(n.squaredNorm() > 1e-24)) n = (at(v, t[1]) - at(v, t[0])).cross(at(v, t[2]) - at(v, t[0]));
  n.normalize();
  Vec3 u = tangent_u(mesh, v, t);
  u -= u.dot(n) * n;
  if (!(u.squaredNorm() > 1e-24)) u = n.unitOrthogonal();
  u.normalize();
  uvn->col(0) = u;
  uvn->col(1) = n.cross(u);
  uvn->col(2) = n;
}

}  // namespace

SurfaceAnchors make_anchors(const body::BodyMesh& mesh, std::span<const float> rest_cloth) {
  const body::ClosestPointQuery query(mesh.vertices, mesh.triangles);
  SurfaceAnchors a;
  const size_t np = rest_cloth.size() / 3;
  a.triangle.resize(np);
  a.bary.resize(3 * np);
  for (size_t p = 0; p < np; ++p) {
    const body::ClosestPoint cp = query.closest(at(rest_cloth, p));
    a.triangle[p] = cp.triangle;
    for (int k = 0; k < 3; ++k) a.bary[3 * p + size_t(k)] = float(cp.barycentric[k]);
  }
  return a;
}

BodyPoser::BodyPoser(const body::Body& body, const kernels::Kernels& kernels)
    : body_(body), lbs_(kernels.make_lbs()) {
  lbs_->set_rig({body.mesh.vertices, body.mesh.joints, body.mesh.weights, body::kBodyInfluences,
                 uint32_t(body.skeleton.size())});
}

std::vector<float> BodyPoser::operator()(const body::Pose& pose) {
  std::vector<float> transforms;
  body::append_skinning_transforms(body_.skeleton, pose, transforms);
  std::vector<float> out(body_.mesh.vertices.size());
  lbs_->run(transforms, {}, out);
  return out;
}

std::vector<std::vector<float>> BodyPoser::batch(std::span<const body::Pose* const> poses) {
  std::vector<float> transforms;
  for (const body::Pose* pose : poses) body::append_skinning_transforms(body_.skeleton, *pose, transforms);
  const size_t floats = body_.mesh.vertices.size();
  std::vector<float> all(poses.size() * floats);
  if (!poses.empty()) lbs_->run(transforms, {}, all);
  std::vector<std::vector<float>> out(poses.size());
  for (size_t b = 0; b < poses.size(); ++b) {
    out[b].assign(all.begin() + std::ptrdiff_t(b * floats), all.begin() + std::ptrdiff_t((b + 1) * floats));
  }
  return out;
}

namespace {

// f(p, a, [U V N]) → the 3-vector for anchor p, for every anchor on the body posed as v.
template <typename F>
std::vector<float> per_anchor(const body::BodyMesh& mesh, std::span<const float> v,
                              const SurfaceAnchors& anchors, F f) {
  const std::vector<Vec3> normals = vertex_normals(mesh, v);
  std::vector<float> out(3 * anchors.triangle.size());
  for (size_t p = 0; p < anchors.triangle.size(); ++p) {
    Vec3 a;
    Eigen::Matrix3d uvn;
    frame(mesh, v, normals, anchors, p, &a, &uvn);
    const Vec3 y = f(p, a, uvn);
    for (int k = 0; k < 3; ++k) out[3 * p + size_t(k)] = float(y[k]);
  }
  return out;
}

}  // namespace

std::vector<float> uvn_offsets(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                               const SurfaceAnchors& anchors, std::span<const float> x) {
  return per_anchor(mesh, body_vertices, anchors, [&](size_t p, const Vec3& a, const Eigen::Matrix3d& uvn) {
    return Vec3(uvn.transpose() * (at(x, p) - a));
  });
}

std::vector<float> apply_uvn(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                             const SurfaceAnchors& anchors, std::span<const float> offsets) {
  return per_anchor(mesh, body_vertices, anchors, [&](size_t p, const Vec3& a, const Eigen::Matrix3d& uvn) {
    return Vec3(a + uvn * at(offsets, p));
  });
}

Method2Result run_method2(const body::BodyMesh& mesh, std::span<const float> posed_body,
                          const SurfaceAnchors& anchors, std::span<const float> gt,
                          std::span<const float> rest_cloth) {
  Method2Result r;
  r.offsets = uvn_offsets(mesh, posed_body, anchors, gt);
  r.um = apply_uvn(mesh, mesh.vertices, anchors, r.offsets);
  r.d.resize(r.um.size());
  for (size_t i = 0; i < r.um.size(); ++i) r.d[i] = r.um[i] - rest_cloth[i];
  return r;
}

}  // namespace kdsm::embed
