#pragma once
// Seeded random LBS inputs for the LBS tests and benchmarks: rest positions in a 2 m box,
// K distinct joints per vertex with positive weights summing to 1, and affine transforms
// (random rotation, scale 0.5–2 per axis, translation within 1 m) — general 3×4
// matrices, not only rigid ones, since glTF armatures carry scale.
#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "kernels/lbs.h"

namespace kdsm::test {

struct RandomRig {
  std::vector<float> rest;
  std::vector<uint32_t> joints;
  std::vector<float> weights;
  uint32_t influences = 0;
  uint32_t num_joints = 0;
  kernels::LbsRig rig() const { return {rest, joints, weights, influences, num_joints}; }
};

inline RandomRig random_rig(uint32_t vertices, uint32_t influences, uint32_t num_joints,
                            uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> pos(-1.0f, 1.0f);
  std::uniform_real_distribution<float> w01(0.05f, 1.0f);
  RandomRig r;
  r.influences = influences;
  r.num_joints = num_joints;
  r.rest.resize(size_t(vertices) * 3);
  for (float& x : r.rest) x = pos(rng);
  std::vector<uint32_t> all(num_joints);
  std::iota(all.begin(), all.end(), 0u);
  for (uint32_t v = 0; v < vertices; ++v) {
    // K distinct joints: a partial Fisher–Yates shuffle.
    for (uint32_t k = 0; k < influences; ++k) {
      std::uniform_int_distribution<uint32_t> pick(k, num_joints - 1);
      std::swap(all[k], all[pick(rng)]);
      r.joints.push_back(all[k]);
    }
    double sum = 0.0;
    std::vector<float> w(influences);
    for (float& x : w) sum += (x = w01(rng));
    for (float x : w) r.weights.push_back(float(x / sum));
  }
  return r;
}

inline std::vector<float> random_transforms(uint32_t poses, uint32_t num_joints, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss;
  std::uniform_real_distribution<double> scale(0.5, 2.0), shift(-1.0, 1.0);
  std::vector<float> t;
  t.reserve(size_t(poses) * num_joints * 12);
  for (size_t i = 0; i < size_t(poses) * num_joints; ++i) {
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(gauss(rng), gauss(rng), gauss(rng), gauss(rng)).normalized();
    const Eigen::Matrix3d m =
        q.toRotationMatrix() * Eigen::Vector3d(scale(rng), scale(rng), scale(rng)).asDiagonal();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) t.push_back(float(m(r, c)));
      t.push_back(float(shift(rng)));
    }
  }
  return t;
}

}  // namespace kdsm::test
