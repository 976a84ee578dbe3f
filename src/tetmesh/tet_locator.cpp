#include "tetmesh/tet_locator.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace kdsm::tetmesh {

TetLocator::TetLocator(const TetMesh& mesh, double cell) : mesh_(mesh) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * v]).cast<double>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  if (cell <= 0) {
    const double volume = (hi - lo).prod();
    cell = std::cbrt(volume / double(std::max<size_t>(1, mesh.num_tets()))) * 2.0;
  }
  cell_ = cell;
  origin_ = lo;
  dims_ = ((hi - lo) / cell).array().floor().cast<int>() + 1;
  const size_t cells = size_t(dims_.x()) * size_t(dims_.y()) * size_t(dims_.z());
  std::vector<uint32_t> count(cells + 1, 0);
  auto for_cells = [&](size_t t, auto&& f) {
    Eigen::Vector3d a = Eigen::Vector3d::Constant(INFINITY), b = -a;
    for (int c = 0; c < 4; ++c) {
      const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * mesh.tets[4 * t + size_t(c)]]).cast<double>();
      a = a.cwiseMin(p);
      b = b.cwiseMax(p);
    }
    const Eigen::Vector3i i0 = ((a - origin_) / cell_).array().floor().cast<int>().max(0);
    const Eigen::Vector3i i1 = ((b - origin_) / cell_).array().floor().cast<int>().min(dims_.array() - 1);
    for (int k = i0.z(); k <= i1.z(); ++k)
      for (int j = i0.y(); j <= i1.y(); ++j)
        for (int i = i0.x(); i <= i1.x(); ++i) f((size_t(k) * size_t(dims_.y()) + size_t(j)) * size_t(dims_.x()) + size_t(i));
  };
  for (size_t t = 0; t < mesh.num_tets(); ++t) for_cells(t, [&](size_t c) { ++count[c + 1]; });
  for (size_t c = 0; c < cells; ++c) count[c + 1] += count[c];
  start_ = count;
  items_.resize(start_.back());
  std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
  for (size_t t = 0; t < mesh.num_tets(); ++t) for_cells(t, [&](size_t c) { items_[fill[c]++] = uint32_t(t); });
}

Eigen::Vector4d TetLocator::barycentric(size_t t, const Eigen::Vector3d& p) const {
  Eigen::Vector3d x[4];
  for (int c = 0; c < 4; ++c) x[c] = Eigen::Map<const Eigen::Vector3f>(&mesh_.vertices[3 * mesh_.tets[4 * t + size_t(c)]]).cast<double>();
  Eigen::Matrix3d m;
  m << x[1] - x[0], x[2] - x[0], x[3] - x[0];
  const Eigen::Vector3d l = m.partialPivLu().solve(p - x[0]);
  return {1.0 - l.sum(), l[0], l[1], l[2]};
}

int64_t TetLocator::locate(const Eigen::Vector3d& p, double tolerance, Eigen::Vector4d* bary) const {
  const Eigen::Vector3i i = ((p - origin_) / cell_).array().floor().cast<int>();
  if ((i.array() < 0).any() || (i.array() >= dims_.array()).any()) return -1;
  const size_t c = (size_t(i.z()) * size_t(dims_.y()) + size_t(i.y())) * size_t(dims_.x()) + size_t(i.x());
  int64_t best = -1;
  double best_min = -INFINITY;
  for (uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
    const Eigen::Vector4d b = barycentric(items_[k], p);
    const double m = b.minCoeff();
    if (m >= -tolerance && m > best_min) {
      best = items_[k];
      best_min = m;
      if (bary) *bary = b;
    }
  }
  return best;
}

}  // namespace kdsm::tetmesh
