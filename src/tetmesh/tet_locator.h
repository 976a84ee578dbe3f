#pragma once
// Point location in a tet mesh on the CPU: a uniform grid of cells, each listing the tets
// whose bounding boxes overlap it. For tests, reports and embedding small point sets; the
// per-pose query over many points is the BVH kernel's job.
#include <Eigen/Core>
#include <vector>

#include "tetmesh/tet_mesh.h"

namespace kdsm::tetmesh {

class TetLocator {
 public:
  // cell: grid cell size in metres (0: twice the mean tet edge).
  explicit TetLocator(const TetMesh& mesh, double cell = 0.0);

  // A tet containing p (all barycentrics ≥ −tolerance), the one with the largest minimum
  // barycentric if several; -1 if none. bary (optional) receives its 4 barycentrics.
  int64_t locate(const Eigen::Vector3d& p, double tolerance = 1e-9,
                 Eigen::Vector4d* bary = nullptr) const;

  // Barycentric coordinates of p in tet t.
  Eigen::Vector4d barycentric(size_t t, const Eigen::Vector3d& p) const;

 private:
  const TetMesh& mesh_;
  Eigen::Vector3d origin_;
  double cell_;
  Eigen::Vector3i dims_;
  std::vector<uint32_t> start_, items_;  // CSR: cell c lists items_[start_[c]..start_[c+1])
};

}  // namespace kdsm::tetmesh
