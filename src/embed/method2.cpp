// Method 2: UVN offsets from the body surface (method2.h; paper §6, Jin et al.).
#include "embed/method2.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "body/closest_point.h"
#include "kernels/lbs.h"

namespace kdsm::embed {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 at(std::span<const float> a, size_t i) { return Vec3(a[3 * i], a[3 * i + 1], a[3 * i + 2]); }

// The frames' arithmetic, each operation spelled out in the order
// compute_shaders/uvn_frames.comp does it (kernels/uvn.h; this file is compiled with
// -ffp-contract=off): no Eigen expression whose evaluation order or fused multiply-adds
// could differ from the device's.
using D3 = std::array<double, 3>;

D3 at3(std::span<const float> a, size_t i) { return {double(a[3 * i]), double(a[3 * i + 1]), double(a[3 * i + 2])}; }
D3 sub(const D3& a, const D3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
D3 cross(const D3& a, const D3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
D3 normalized(D3 a) {
  const double z = dot(a, a);
  if (z > 0) {
    const double s = std::sqrt(z);
    for (double& c : a) c /= s;
  }
  return a;
}
// b0 x + b1 y + b2 z.
D3 blend(const float* b, const D3& x, const D3& y, const D3& z) {
  D3 r;
  for (int c = 0; c < 3; ++c) r[c] = double(b[0]) * x[c] + double(b[1]) * y[c] + double(b[2]) * z[c];
  return r;
}
// A unit vector orthogonal to n (Eigen's unitOrthogonal, written out).
D3 unit_orthogonal(const D3& n) {
  const double precision = 1e-12;
  if (!(std::abs(n[0]) <= std::abs(n[2]) * precision) || !(std::abs(n[1]) <= std::abs(n[2]) * precision)) {
    const double inv = 1.0 / std::sqrt(n[0] * n[0] + n[1] * n[1]);
    return {-n[1] * inv, n[0] * inv, 0.0};
  }
  const double inv = 1.0 / std::sqrt(n[1] * n[1] + n[2] * n[2]);
  return {0.0, -n[2] * inv, n[1] * inv};
}

// Area-weighted vertex normals of the mesh posed as v (#B×3), not normalised: each vertex
// sums its triangles' edge cross products in the triangles' order.
std::vector<D3> vertex_normals(const body::BodyMesh& mesh, std::span<const float> v) {
  std::vector<D3> n(v.size() / 3, D3{0.0, 0.0, 0.0});
  for (size_t f = 0; f < mesh.num_triangles(); ++f) {
    const uint32_t* t = &mesh.triangles[3 * f];
    const D3 x0 = at3(v, t[0]);
    const D3 c = cross(sub(at3(v, t[1]), x0), sub(at3(v, t[2]), x0));
    for (int k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) n[t[k]][size_t(a)] += c[size_t(a)];
    }
  }
  return n;
}

}  // namespace

std::array<double, 3> tangent_rule(const body::BodyMesh& mesh, uint32_t triangle) {
  const uint32_t* t = &mesh.triangles[3 * size_t(triangle)];
  if (mesh.texcoords.size() == 2 * mesh.num_vertices()) {
    const float* uv0 = &mesh.texcoords[2 * size_t(t[0])];
    const float* uv1 = &mesh.texcoords[2 * size_t(t[1])];
    const float* uv2 = &mesh.texcoords[2 * size_t(t[2])];
    const double du1 = double(uv1[0]) - uv0[0], dv1 = double(uv1[1]) - uv0[1];
    const double du2 = double(uv2[0]) - uv0[0], dv2 = double(uv2[1]) - uv0[1];
    const double det = du1 * dv2 - du2 * dv1;
    const double scale = std::abs(du1) + std::abs(dv1) + std::abs(du2) + std::abs(dv2);
    // ∂x/∂u = (dv2 e1 − dv1 e2) / det
    if (std::abs(det) > 1e-12 * scale * scale) return {dv2, -dv1, det};
  }
  if (mesh.tangents.size() == 3 * mesh.num_vertices()) {
    // α r1 + β r2 nearest the corners' mean rest tangent τ in the rest triangle (r1, r2 its
    // rest edges): the same combination of the posed edges.
    const std::span<const float> rest(mesh.vertices);
    const Vec3 r1 = at(rest, t[1]) - at(rest, t[0]), r2 = at(rest, t[2]) - at(rest, t[0]);
    const std::span<const float> tan(mesh.tangents);
    const Vec3 tau = at(tan, t[0]) + at(tan, t[1]) + at(tan, t[2]);
    const double a11 = r1.dot(r1), a12 = r1.dot(r2), a22 = r2.dot(r2), b1 = r1.dot(tau), b2 = r2.dot(tau);
    const double det = a11 * a22 - a12 * a12;
    if (det > 1e-12 * a11 * a22 && tau.squaredNorm() > 1e-12) return {a22 * b1 - a12 * b2, a11 * b2 - a12 * b1, det};
  }
  return {1, 0, 0};
}

namespace {

// Anchor point and frame (columns U, V, N) of anchor p on the mesh posed as v.
void frame(const body::BodyMesh& mesh, std::span<const float> v, const std::vector<D3>& normals,
           const SurfaceAnchors& a, size_t p, Vec3* point, Eigen::Matrix3d* uvn) {
  const uint32_t f = a.triangle[p];
  const uint32_t* t = &mesh.triangles[3 * size_t(f)];
  const float* b = &a.bary[3 * p];
  const D3 x0 = at3(v, t[0]), x1 = at3(v, t[1]), x2 = at3(v, t[2]);
  const D3 at_anchor = blend(b, x0, x1, x2);
  D3 n = blend(b, normalized(normals[t[0]]), normalized(normals[t[1]]), normalized(normals[t[2]]));
  const D3 e1 = sub(x1, x0), e2 = sub(x2, x0);
  if (!(dot(n, n) > 1e-24)) n = cross(e1, e2);
  n = normalized(n);
  const std::array<double, 3> r = tangent_rule(mesh, f);
  D3 u = e1;
  if (r[2] != 0) {
    for (int c = 0; c < 3; ++c) u[size_t(c)] = (r[0] * e1[size_t(c)] + r[1] * e2[size_t(c)]) / r[2];
  }
  const double along = dot(u, n);
  for (int c = 0; c < 3; ++c) u[size_t(c)] = u[size_t(c)] - along * n[size_t(c)];
  if (!(dot(u, u) > 1e-24)) u = unit_orthogonal(n);
  u = normalized(u);
  const D3 w = cross(n, u);
  for (int c = 0; c < 3; ++c) {
    (*point)[c] = at_anchor[size_t(c)];
    (*uvn)(c, 0) = u[size_t(c)];
    (*uvn)(c, 1) = w[size_t(c)];
    (*uvn)(c, 2) = n[size_t(c)];
  }
}

}  // namespace

std::vector<float> body_tangent_field(const body::Body& body, int smoothing) {
  const body::BodyMesh& mesh = body.mesh;
  const body::Skeleton& s = body.skeleton;
  const size_t nv = mesh.num_vertices(), nj = s.size();
  // Each joint's direction.
  const std::vector<Eigen::Affine3d> g = body::global_transforms(s, body::Pose::rest(s));
  std::vector<std::vector<size_t>> children(nj);
  for (size_t j = 0; j < nj; ++j) {
    if (s.parents[j] >= 0) children[size_t(s.parents[j])].push_back(j);
  }
  std::vector<size_t> below(nj, 1);  // joints in the subtree
  for (size_t j = nj; j-- > 0;) {
    if (s.parents[j] >= 0) below[size_t(s.parents[j])] += below[j];
  }
  std::vector<Vec3> dir(nj, Vec3::UnitY());
  for (size_t j = 0; j < nj; ++j) {  // parents come first
    if (children[j].empty()) {
      if (s.parents[j] >= 0) dir[j] = dir[size_t(s.parents[j])];
      continue;
    }
    Vec3 mean = Vec3::Zero();
    size_t largest = children[j][0];
    for (size_t c : children[j]) {
      mean += g[c].translation();
      if (below[c] > below[largest]) largest = c;
    }
    Vec3 d = mean / double(children[j].size()) - g[j].translation();
    if (d.norm() < 1e-3 * (g[largest].translation() - g[j].translation()).norm() || d.norm() < 1e-9) {
      d = g[largest].translation() - g[j].translation();
    }
    if (d.norm() > 1e-9) dir[j] = d.normalized();
    // Legs point down and the torso up: turned to point up as well, the blend at the hips
    // adds where it would cancel.
    if (dir[j].y() < -0.5) dir[j] = -dir[j];
  }
  // The blend, tangent to the normals.
  std::vector<Vec3> area_normals;
  for (const D3& a : vertex_normals(mesh, mesh.vertices)) area_normals.emplace_back(a[0], a[1], a[2]);
  std::vector<Vec3> n(nv), t(nv, Vec3::Zero());
  const size_t k = mesh.weights.size() / std::max<size_t>(nv, 1);
  for (size_t v = 0; v < nv; ++v) {
    n[v] = area_normals[v].norm() > 0 ? area_normals[v].normalized() : Vec3::UnitZ();
    Vec3 b = Vec3::Zero();
    for (size_t i = 0; i < k; ++i) b += double(mesh.weights[k * v + i]) * dir[mesh.joints[k * v + i]];
    t[v] = b - b.dot(n[v]) * n[v];
  }
  // One-ring smoothing, in place by rounds (Jacobi: each round reads the last).
  std::vector<std::vector<uint32_t>> ring(nv);
  for (size_t f = 0; f < mesh.num_triangles(); ++f) {
    const uint32_t* tri = &mesh.triangles[3 * f];
    for (int a = 0; a < 3; ++a) ring[tri[a]].push_back(tri[(a + 1) % 3]);
  }
  for (int round = 0; round < smoothing; ++round) {
    std::vector<Vec3> next(nv);
    for (size_t v = 0; v < nv; ++v) {
      Vec3 sum = t[v];
      for (uint32_t u : ring[v]) sum += t[u];
      next[v] = sum - sum.dot(n[v]) * n[v];
    }
    t = std::move(next);
  }
  std::vector<float> out(3 * nv);
  for (size_t v = 0; v < nv; ++v) {
    const Vec3 u = t[v].norm() > 1e-12 ? Vec3(t[v].normalized()) : Vec3(n[v].unitOrthogonal());
    for (int a = 0; a < 3; ++a) out[3 * v + size_t(a)] = float(u[a]);
  }
  return out;
}

body::BodyMesh framed_body_mesh(const body::Body& body) {
  body::BodyMesh mesh = body.mesh;
  if (mesh.texcoords.size() != 2 * mesh.num_vertices()) mesh.tangents = body_tangent_field(body);
  return mesh;
}

SurfaceAnchors make_anchors(const body::BodyMesh& mesh, std::span<const float> rest_cloth) {
  const body::ClosestPointQuery query(mesh.vertices, mesh.triangles);
  SurfaceAnchors a;
  const size_t np = rest_cloth.size() / 3;
  a.triangle.resize(np);
  a.bary.resize(3 * np);
#pragma omp parallel for schedule(dynamic, 256)
  for (int64_t i = 0; i < int64_t(np); ++i) {
    const auto p = size_t(i);
    const body::ClosestPoint cp = query.closest(at(rest_cloth, p));
    a.triangle[p] = cp.triangle;
    for (int k = 0; k < 3; ++k) a.bary[3 * p + size_t(k)] = float(cp.barycentric[k]);
  }
  return a;
}

AnchorRegion anchor_region(const body::BodyMesh& body, const SurfaceAnchors& anchors) {
  const size_t nv = body.num_vertices(), nf = body.num_triangles();
  std::vector<uint8_t> corner(nv, 0);  // a corner of an anchor's triangle
  for (uint32_t t : anchors.triangle) {
    for (int k = 0; k < 3; ++k) corner[body.triangles[3 * size_t(t) + size_t(k)]] = 1;
  }
  std::vector<uint8_t> keep_face(nf, 0), keep_vertex(nv, 0);
  for (size_t f = 0; f < nf; ++f) {
    const uint32_t* t = &body.triangles[3 * f];
    if (!(corner[t[0]] || corner[t[1]] || corner[t[2]])) continue;
    keep_face[f] = 1;
    for (int k = 0; k < 3; ++k) keep_vertex[t[k]] = 1;
  }
  AnchorRegion r;
  std::vector<uint32_t> local(nv, UINT32_MAX);
  const bool textured = body.texcoords.size() == 2 * nv;
  for (size_t v = 0; v < nv; ++v) {
    if (!keep_vertex[v]) continue;
    local[v] = uint32_t(r.vertices.size());
    r.vertices.push_back(uint32_t(v));
    r.mesh.vertices.insert(r.mesh.vertices.end(), &body.vertices[3 * v], &body.vertices[3 * v] + 3);
    if (textured) r.mesh.texcoords.insert(r.mesh.texcoords.end(), &body.texcoords[2 * v], &body.texcoords[2 * v] + 2);
    if (body.tangents.size() == 3 * nv) {
      r.mesh.tangents.insert(r.mesh.tangents.end(), &body.tangents[3 * v], &body.tangents[3 * v] + 3);
    }
  }
  std::vector<uint32_t> face(nf, UINT32_MAX);
  for (size_t f = 0; f < nf; ++f) {
    if (!keep_face[f]) continue;
    face[f] = uint32_t(r.mesh.triangles.size() / 3);
    for (int k = 0; k < 3; ++k) r.mesh.triangles.push_back(local[body.triangles[3 * f + size_t(k)]]);
  }
  r.anchors.bary = anchors.bary;
  r.anchors.triangle.resize(anchors.triangle.size());
  for (size_t p = 0; p < anchors.triangle.size(); ++p) r.anchors.triangle[p] = face[anchors.triangle[p]];
  return r;
}

BodyPoser::BodyPoser(const body::Body& body, const kernels::Kernels& kernels, std::vector<uint32_t> only)
    : body_(body), lbs_(kernels.make_lbs()), only_(std::move(only)) {
  lbs_->set_rig({body.mesh.vertices, body.mesh.joints, body.mesh.weights, body::kBodyInfluences,
                 uint32_t(body.skeleton.size())});
}

std::vector<float> BodyPoser::operator()(const body::Pose& pose) {
  std::vector<float> transforms;
  body::append_skinning_transforms(body_.skeleton, pose, transforms);
  std::vector<float> out(floats());
  lbs_->run(transforms, only_, out);
  return out;
}

std::vector<std::vector<float>> BodyPoser::batch(std::span<const body::Pose* const> poses) {
  std::vector<float> transforms;
  for (const body::Pose* pose : poses) body::append_skinning_transforms(body_.skeleton, *pose, transforms);
  const size_t floats = this->floats();
  std::vector<float> all(poses.size() * floats);
  if (!poses.empty()) lbs_->run(transforms, only_, all);
  std::vector<std::vector<float>> out(poses.size());
  for (size_t b = 0; b < poses.size(); ++b) {
    out[b].assign(all.begin() + std::ptrdiff_t(b * floats), all.begin() + std::ptrdiff_t((b + 1) * floats));
  }
  return out;
}

namespace {

// f(p, frame) → the 3-vector for anchor p.
template <typename F>
std::vector<float> per_anchor(const std::vector<AnchorFrame>& frames, F f) {
  std::vector<float> out(3 * frames.size());
  for (size_t p = 0; p < frames.size(); ++p) {
    const Vec3 y = f(p, frames[p]);
    for (int k = 0; k < 3; ++k) out[3 * p + size_t(k)] = float(y[k]);
  }
  return out;
}

// o = [U V N]ᵀ (x − a), each component a dot product in order.
std::vector<float> offsets_in(const std::vector<AnchorFrame>& frames, std::span<const float> x) {
  return per_anchor(frames, [&](size_t p, const AnchorFrame& f) {
    const D3 y = sub(at3(x, p), D3{f.point[0], f.point[1], f.point[2]});
    Vec3 o;
    for (int c = 0; c < 3; ++c) o[c] = f.uvn(0, c) * y[0] + f.uvn(1, c) * y[1] + f.uvn(2, c) * y[2];
    return o;
  });
}

// a + U o₀ + V o₁ + N o₂.
std::vector<float> applied_in(const std::vector<AnchorFrame>& frames, std::span<const float> offsets) {
  return per_anchor(frames, [&](size_t p, const AnchorFrame& f) {
    const D3 o = at3(offsets, p);
    Vec3 y;
    for (int c = 0; c < 3; ++c) y[c] = f.point[c] + (f.uvn(c, 0) * o[0] + f.uvn(c, 1) * o[1] + f.uvn(c, 2) * o[2]);
    return y;
  });
}

}  // namespace

std::vector<AnchorFrame> anchor_frames(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                                       const SurfaceAnchors& anchors) {
  const std::vector<D3> normals = vertex_normals(mesh, body_vertices);
  std::vector<AnchorFrame> out(anchors.triangle.size());
  for (size_t p = 0; p < out.size(); ++p) frame(mesh, body_vertices, normals, anchors, p, &out[p].point, &out[p].uvn);
  return out;
}

std::vector<float> uvn_offsets(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                               const SurfaceAnchors& anchors, std::span<const float> x) {
  return offsets_in(anchor_frames(mesh, body_vertices, anchors), x);
}

std::vector<float> apply_uvn(const body::BodyMesh& mesh, std::span<const float> body_vertices,
                             const SurfaceAnchors& anchors, std::span<const float> offsets) {
  return applied_in(anchor_frames(mesh, body_vertices, anchors), offsets);
}

void set_uvn_rig(kernels::UvnKernel& kernel, const body::BodyMesh& mesh, const SurfaceAnchors& anchors,
                 const std::vector<AnchorFrame>& rest) {
  const size_t np = anchors.triangle.size();
  std::vector<double> rules(3 * np), frames(12 * np);
  for (size_t p = 0; p < np; ++p) {
    const std::array<double, 3> r = tangent_rule(mesh, anchors.triangle[p]);
    std::copy(r.begin(), r.end(), rules.begin() + std::ptrdiff_t(3 * p));
    for (int c = 0; c < 3; ++c) {
      frames[12 * p + size_t(c)] = rest[p].point[c];
      for (int k = 0; k < 3; ++k) frames[12 * p + 3 * size_t(k + 1) + size_t(c)] = rest[p].uvn(c, k);
    }
  }
  kernel.set_rig({mesh.triangles, uint32_t(mesh.num_vertices()), anchors.triangle, anchors.bary, rules, frames});
}

Method2Result run_method2(const body::BodyMesh& mesh, std::span<const float> posed_body,
                          const SurfaceAnchors& anchors, std::span<const float> gt,
                          std::span<const float> rest_cloth, const std::vector<AnchorFrame>* rest) {
  Method2Result r;
  r.offsets = uvn_offsets(mesh, posed_body, anchors, gt);
  r.um = rest ? applied_in(*rest, r.offsets) : apply_uvn(mesh, mesh.vertices, anchors, r.offsets);
  r.d.resize(r.um.size());
  for (size_t i = 0; i < r.um.size(); ++i) r.d[i] = r.um[i] - rest_cloth[i];
  return r;
}

}  // namespace kdsm::embed
