#pragma once
// A dense scalar field on a regular grid: node (i, j, k) sits at origin + spacing·(i, j, k),
// values stored x fastest. Metres.
#include <Eigen/Core>
#include <vector>

namespace kdsm::levelset {

struct Grid3 {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double spacing = 0.01;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();  // nodes per axis
  std::vector<float> values;                        // dims.prod() values

  size_t index(int i, int j, int k) const {
    return (size_t(k) * size_t(dims.y()) + size_t(j)) * size_t(dims.x()) + size_t(i);
  }
  float at(int i, int j, int k) const { return values[index(i, j, k)]; }
  Eigen::Vector3d node(int i, int j, int k) const {
    return origin + spacing * Eigen::Vector3d(i, j, k);
  }
  Eigen::Vector3d max_corner() const { return node(dims.x() - 1, dims.y() - 1, dims.z() - 1); }
  // Trilinear interpolation at p; points outside the grid take the nearest boundary
  // value plus their distance to the grid (a lower bound of the distance there).
  double sample(const Eigen::Vector3d& p) const;
};

}  // namespace kdsm::levelset
