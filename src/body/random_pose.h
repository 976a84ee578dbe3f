#pragma once
// Random poses within simple per-joint limits, matched by joint name without its
// "namespace:" prefix, for reports and tests until the dataset's pose sampler exists.
// Rotations are X·Y·Z Euler angles drawn uniformly within ±limit per axis; joints without
// a limit keep their rest rotation. Seeded and reproducible.
#include <cstdint>
#include <random>

#include "body/skeleton.h"

namespace kdsm::body {

// Limit of a joint in degrees (0: not posed): spine ±15–20, shoulders ±10, arms ±60,
// forearms ±60, hands ±30, neck and head ±20, legs ±30 (feet ±15).
double pose_limit_deg(const std::string& joint_name);

Pose random_pose(const Skeleton& skeleton, std::mt19937_64& rng);

}  // namespace kdsm::body
