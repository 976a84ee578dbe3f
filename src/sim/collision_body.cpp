// The decimated collision body (collision_body.h), through OpenMesh's decimater.
#include "sim/collision_body.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>

namespace kdsm::sim {
namespace {

struct Traits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using Mesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

double triangle_area(const body::BodyMesh& m, size_t f) {
  const float* a = &m.vertices[3 * m.triangles[3 * f]];
  const float* b = &m.vertices[3 * m.triangles[3 * f + 1]];
  const float* c = &m.vertices[3 * m.triangles[3 * f + 2]];
  const double u[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
  const double v[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  return 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

// Each vertex of the piece → the piece's first vertex at the same position (bit for bit):
// glTF meshes split vertices along texture and normal seams, which would leave the surface
// open there (an open edge has no inside, and the decimater keeps it as a border).
std::vector<uint32_t> weld(const body::BodyMesh& m, const body::BodyPiece& piece) {
  std::vector<uint32_t> rep(m.num_vertices());
  std::map<std::array<uint32_t, 3>, uint32_t> first;
  for (uint32_t v = piece.first_vertex; v < piece.first_vertex + piece.num_vertices; ++v) {
    std::array<uint32_t, 3> key;
    std::memcpy(key.data(), &m.vertices[3 * size_t(v)], sizeof key);
    rep[v] = first.emplace(key, v).first->second;
  }
  return rep;
}

}  // namespace

CollisionBody make_collision_body(const body::Body& body, const CollisionBodyConfig& config) {
  const body::BodyMesh& m = body.mesh;
  std::vector<body::BodyPiece> pieces = body.pieces;
  if (pieces.empty()) pieces.push_back({"body", 0, uint32_t(m.num_vertices()), 0, uint32_t(m.num_triangles())});
  double total_area = 0;
  std::vector<double> area(pieces.size(), 0.0);
  for (size_t p = 0; p < pieces.size(); ++p) {
    for (uint32_t f = pieces[p].first_triangle; f < pieces[p].first_triangle + pieces[p].num_triangles; ++f) {
      area[p] += triangle_area(m, f);
    }
    total_area += area[p];
  }
  CollisionBody out;
  std::vector<int64_t> local(m.num_vertices(), -1);
  auto emit = [&](uint32_t body_vertex) {
    if (local[body_vertex] < 0) {
      local[body_vertex] = int64_t(out.vertices.size());
      out.vertices.push_back(body_vertex);
    }
    out.triangles.push_back(uint32_t(local[body_vertex]));
  };
  for (size_t p = 0; p < pieces.size(); ++p) {
    const body::BodyPiece& piece = pieces[p];
    const std::vector<uint32_t> rep = weld(m, piece);
    auto corners = [&](uint32_t f) {
      const uint32_t* t = &m.triangles[3 * size_t(f)];
      return std::array<uint32_t, 3>{rep[t[0]], rep[t[1]], rep[t[2]]};
    };
    Mesh mesh;
    OpenMesh::VPropHandleT<uint32_t> origin;
    mesh.add_property(origin);
    std::vector<Mesh::VertexHandle> handle(m.num_vertices());
    auto vertex = [&](uint32_t k) {
      if (!handle[k].is_valid()) {
        handle[k] = mesh.add_vertex(Mesh::Point(m.vertices[3 * k], m.vertices[3 * k + 1], m.vertices[3 * k + 2]));
        mesh.property(origin, handle[k]) = k;
      }
      return handle[k];
    };
    bool refused = false;
    for (uint32_t f = piece.first_triangle; f < piece.first_triangle + piece.num_triangles && !refused; ++f) {
      const std::array<uint32_t, 3> t = corners(f);
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
      refused = !mesh.add_face(vertex(t[0]), vertex(t[1]), vertex(t[2])).is_valid();
    }
    const size_t budget = std::max<size_t>(64, size_t(double(config.triangles) * area[p] / std::max(total_area, 1e-30)));
    if (refused || piece.num_triangles <= budget) {
      out.kept_whole += refused ? 1 : 0;
      for (uint32_t f = piece.first_triangle; f < piece.first_triangle + piece.num_triangles; ++f) {
        const std::array<uint32_t, 3> t = corners(f);
        if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
        for (int c = 0; c < 3; ++c) emit(t[c]);
      }
      continue;
    }
    mesh.request_vertex_status();
    mesh.request_edge_status();
    mesh.request_face_status();
    mesh.request_face_normals();
    mesh.update_face_normals();
    OpenMesh::Decimater::DecimaterT<Mesh> decimater(mesh);
    OpenMesh::Decimater::ModQuadricT<Mesh>::Handle quadric;
    OpenMesh::Decimater::ModNormalFlippingT<Mesh>::Handle flips;
    OpenMesh::Decimater::ModAspectRatioT<Mesh>::Handle aspect;
    decimater.add(quadric);
    decimater.add(flips);
    if (config.max_aspect > 0) {
      decimater.add(aspect);
      decimater.module(aspect).set_aspect_ratio(float(config.max_aspect));
      decimater.module(aspect).set_binary(true);
    }
    decimater.module(quadric).set_max_err(config.max_error * config.max_error);
    decimater.initialize();
    decimater.decimate_to_faces(0, budget);
    mesh.garbage_collection();
    for (const Mesh::FaceHandle f : mesh.faces()) {
      for (const Mesh::VertexHandle v : mesh.fv_range(f)) emit(mesh.property(origin, v));
    }
  }
  return out;
}

}  // namespace kdsm::sim
