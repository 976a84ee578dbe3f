#pragma once
// The built-in sample's pose distribution (DESIGN.md §7): the joint limits the pose sampler
// (dataset/pose_sampler.h) draws within, and the seed every command starts from.
//
// Limits are Euler angles (degrees) about the model axes of the T-pose — x to the
// character's left, y up, z forward — applied at each joint as R = Rz·Ry·Rx and carried
// into the joint's own frame by its rest orientation, so one table serves any skeleton
// with the standard joint names (matched without "namespace:" prefixes).
//
//   joint          x (bend fwd+)   y (twist / swing)   z (side / raise)
//   Spine/1/2      −10 … 25        −15 … 15            −10 … 10
//   Neck           −15 … 15        −15 … 15            −15 … 15
//   L/R Shoulder     0             −10 … 10            −10 … 10 (mirrored)
//   LeftArm        −45 … 45        −90 … 30 (fwd −)    −80 … 40 (raise +)
//   RightArm       −45 … 45        −30 … 90 (fwd +)    −40 … 80 (raise −)
//   LeftForeArm    −30 … 30        −140 … 0 (flex −)     0
//   RightForeArm   −30 … 30          0 … 140 (flex +)    0
//   L/R Hand (with wrists)  0      −20 … 20            −30 … 30
#include <array>
#include <cstdint>
#include <vector>

namespace kdsm::sample {

struct JointLimit {
  const char* joint;  // bare name
  std::array<double, 3> min_deg, max_deg;  // about model x, y, z
};

// The upper-body limits above; with `wrists`, the hands too.
std::vector<JointLimit> upper_body_limits(bool wrists);

// The pose sampler's seed when a command is given no --seed.
inline constexpr uint64_t kPoseSeed = 1;

}  // namespace kdsm::sample
