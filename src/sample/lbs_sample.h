#pragma once
// A generated stand-in for a skinned KDSM, for the LBS demo and benchmarks until the real
// KDSM builder exists: a human-proportioned skeleton (Y up, facing +Z, 1.75 m, the joint
// names of DESIGN.md §7), V points scattered through capsules around its bones, smooth
// inverse-distance bone weights (K kept per point, rows summing to 1), and seeded random
// poses within simple joint limits with their skinning transforms.
#include <cstdint>
#include <vector>

#include "body/skeleton.h"

namespace kdsm::sample {

struct LbsSampleConfig {
  uint32_t vertices = 100000;
  uint32_t influences = 4;  // K, 1..8
  uint32_t poses = 64;
  uint64_t seed = 1;
};

struct LbsSample {
  body::Skeleton skeleton;
  std::vector<float> rest;        // #V×3, metres
  std::vector<uint32_t> joints;   // #V×K
  std::vector<float> weights;     // #V×K, rows sum to 1
  uint32_t influences = 0;
  std::vector<body::Pose> poses;  // B
  std::vector<float> transforms;  // B×J×12, T_j(θ_b) row-major 3×4
};

// The skeleton alone: the built-in mannequin's (body/mannequin.h).
body::Skeleton sample_skeleton();

LbsSample make_lbs_sample(const LbsSampleConfig& config);

}  // namespace kdsm::sample
