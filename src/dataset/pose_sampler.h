#pragma once
// Random upper-body poses within joint limits, and the network's 90-number pose input
// (DESIGN.md §7, §9).
//
// The limits are the sample's (sample/pose_limits.h: Euler angles about the T-pose's model
// axes, one table for any skeleton with the standard joint names). Angles are drawn
// uniformly within them from a seeded stream; the same seed gives the same poses.
#include <array>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "body/skeleton.h"
#include "sample/pose_limits.h"

namespace kdsm::dataset {

// The ten joints of the network input, in order: Spine, Spine1, Spine2, Neck,
// LeftShoulder, LeftArm, LeftForeArm, RightShoulder, RightArm, RightForeArm.
extern const std::array<const char*, 10> kNetworkJoints;

struct PoseSample {
  body::Pose pose;
  std::vector<std::array<double, 3>> angles_deg;  // per limited joint, as drawn
};

class PoseSampler {
 public:
  // Throws kdsm::Error (stage "poses", kInput) naming a limited joint the skeleton lacks.
  PoseSampler(const body::Skeleton& skeleton, uint64_t seed, bool wrists = false);
  // The next pose. Its quaternions are rounded to float (unit to ~1e-7), so that a float32
  // copy of them (rotations.npy) is the pose exactly.
  PoseSample next();
  const std::vector<sample::JointLimit>& limits() const { return limits_; }
  const std::vector<int>& joints() const { return joints_; }  // skeleton index per limit

  // The local rotation at skeleton joint j of model-axis Euler angles (degrees).
  Eigen::Quaterniond local_rotation(int j, const std::array<double, 3>& angles_deg) const;

 private:
  const body::Skeleton& skeleton_;
  std::vector<sample::JointLimit> limits_;
  std::vector<int> joints_;
  std::vector<Eigen::Quaterniond> rest_global_;  // rest orientation of each joint
  std::mt19937_64 rng_;
};

// The 90 numbers: the 3×3 rotation part (row-major) of T_j(θ) = G_j(θ) G_j(rest)⁻¹ for the
// ten kNetworkJoints, in order. Throws when the skeleton lacks one of them.
std::array<float, 90> network_input(const body::Skeleton& skeleton, const body::Pose& pose);

// Poses from an N×J×4 rotations .npy (w, x, y, z per joint; rotations.npy of a dataset). A
// pose with a non-finite quaternion, or one off unit length by more than 1e-3, is kept as
// the rest pose with its reason in error[pose] (it fails alone). A quaternion unit to float
// precision is taken exactly, so a dataset's poses come back bit for bit. Throws
// kdsm::Error (stage "poses", kInput) for a file of another shape.
std::vector<body::Pose> read_pose_rotations(const std::filesystem::path& path, const body::Skeleton& skeleton,
                                            std::vector<std::string>& error);

}  // namespace kdsm::dataset
