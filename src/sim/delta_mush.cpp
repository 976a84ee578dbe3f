// DeltaMush (delta_mush.h).
#include "sim/delta_mush.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <string>

#include "base/error.h"

namespace kdsm::sim {
namespace {

using Vec3 = Eigen::Vector3d;
Vec3 at(const std::vector<double>& x, size_t v) { return {x[3 * v], x[3 * v + 1], x[3 * v + 2]}; }

}  // namespace

DeltaMush::DeltaMush(std::span<const float> rest, std::span<const uint32_t> triangles, int iterations)
    : iterations_(iterations) {
  const size_t nv = rest.size() / 3;
  if (iterations < 0 || rest.size() % 3 || triangles.size() % 3) {
    throw Error("sim", ErrorKind::kInput, "delta mush: needs #V×3 positions, #F×3 triangles and iterations ≥ 0");
  }
  std::vector<std::vector<uint32_t>> ring(nv);
  for (size_t f = 0; f < triangles.size(); f += 3) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = triangles[f + size_t(k)], b = triangles[f + size_t(k + 1) % 3];
      if (a >= nv || b >= nv) throw Error("sim", ErrorKind::kInput, "delta mush: a triangle index out of range");
      ring[a].push_back(b);
      ring[b].push_back(a);
    }
  }
  start_.assign(1, 0);
  for (auto& r : ring) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
    neighbours_.insert(neighbours_.end(), r.begin(), r.end());
    start_.push_back(uint32_t(neighbours_.size()));
  }
  if (iterations_ == 0) return;
  smoothed_rest_.assign(rest.begin(), rest.end());
  smooth(smoothed_rest_);
  delta_.resize(3 * nv);
  for (size_t i = 0; i < 3 * nv; ++i) delta_[i] = double(rest[i]) - smoothed_rest_[i];
}

void DeltaMush::smooth(std::vector<double>& x) const {
  const size_t nv = x.size() / 3;
  std::vector<double> y(x.size());
  for (int it = 0; it < iterations_; ++it) {
    for (size_t v = 0; v < nv; ++v) {
      const uint32_t b = start_[v], e = start_[v + 1];
      if (b == e) {
        for (int c = 0; c < 3; ++c) y[3 * v + size_t(c)] = x[3 * v + size_t(c)];
        continue;
      }
      Vec3 mean = Vec3::Zero();
      for (uint32_t k = b; k < e; ++k) mean += at(x, neighbours_[k]);
      const Vec3 r = 0.5 * at(x, v) + 0.5 * mean / double(e - b);
      for (int c = 0; c < 3; ++c) y[3 * v + size_t(c)] = r[c];
    }
    x.swap(y);
  }
}

void DeltaMush::apply(std::span<float> skinned) const {
  if (iterations_ == 0) return;
  if (skinned.size() != delta_.size()) throw Error("sim", ErrorKind::kInput, "delta mush: another vertex count than its rest mesh");
  std::vector<double> s(skinned.begin(), skinned.end());
  smooth(s);
  const ptrdiff_t nv = ptrdiff_t(s.size() / 3);
  for (ptrdiff_t i = 0; i < nv; ++i) {
    const size_t v = size_t(i);
    // The rotation that best takes the smoothed rest ring onto the smoothed posed one
    // (Kabsch: the polar factor of Σ qⱼ pⱼᵀ), applied to the rest detail.
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (uint32_t k = start_[v]; k < start_[v + 1]; ++k) {
      const uint32_t j = neighbours_[k];
      cov += (at(s, j) - at(s, v)) * (at(smoothed_rest_, j) - at(smoothed_rest_, v)).transpose();
    }
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    if (start_[v + 1] - start_[v] >= 2) {
      const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
      Eigen::Matrix3d u = svd.matrixU();
      if ((u * svd.matrixV().transpose()).determinant() < 0) u.col(2) *= -1;
      r = u * svd.matrixV().transpose();
    }
    const Vec3 p = at(s, v) + r * at(delta_, v);
    for (int c = 0; c < 3; ++c) skinned[3 * v + size_t(c)] = float(p[c]);
  }
}

}  // namespace kdsm::sim
