#include "tetmesh/tet_mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace kdsm::tetmesh {
namespace {

Eigen::Vector3d corner(const TetMesh& m, size_t t, int c) {
  return Eigen::Map<const Eigen::Vector3f>(&m.vertices[3 * m.tets[4 * t + size_t(c)]]).cast<double>();
}

}  // namespace

double tet_volume(const TetMesh& m, size_t t) {
  const Eigen::Vector3d a = corner(m, t, 0);
  return (corner(m, t, 1) - a).dot((corner(m, t, 2) - a).cross(corner(m, t, 3) - a)) / 6.0;
}

std::array<double, 6> dihedral_angles(const TetMesh& m, size_t t) {
  Eigen::Vector3d p[4];
  for (int c = 0; c < 4; ++c) p[c] = corner(m, t, c);
  // Outward face normals; face i is opposite vertex i.
  Eigen::Vector3d n[4];
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d& a = p[(i + 1) % 4];
    const Eigen::Vector3d& b = p[(i + 2) % 4];
    const Eigen::Vector3d& c = p[(i + 3) % 4];
    n[i] = (b - a).cross(c - a).normalized();
    if (n[i].dot(p[i] - a) > 0) n[i] = -n[i];
  }
  std::array<double, 6> out{};
  int k = 0;
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) {
      out[size_t(k++)] = 180.0 - std::acos(std::clamp(n[i].dot(n[j]), -1.0, 1.0)) * 180.0 / M_PI;
    }
  }
  return out;
}

TetQuality quality(const TetMesh& m) {
  TetQuality q;
  q.min_dihedral_deg = q.min_volume = q.min_edge = INFINITY;
  q.max_dihedral_deg = q.max_volume = q.max_edge = -INFINITY;
  for (size_t t = 0; t < m.num_tets(); ++t) {
    const double v = tet_volume(m, t);
    q.min_volume = std::min(q.min_volume, v);
    q.max_volume = std::max(q.max_volume, v);
    if (v <= 0) ++q.inverted;
    for (double a : dihedral_angles(m, t)) {
      q.min_dihedral_deg = std::min(q.min_dihedral_deg, a);
      q.max_dihedral_deg = std::max(q.max_dihedral_deg, a);
    }
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        const double e = (corner(m, t, i) - corner(m, t, j)).norm();
        q.min_edge = std::min(q.min_edge, e);
        q.max_edge = std::max(q.max_edge, e);
      }
    }
  }
  return q;
}

}  // namespace kdsm::tetmesh
