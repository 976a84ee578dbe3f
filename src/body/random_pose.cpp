#include "body/random_pose.h"

#include <cmath>

#include "levelset/level_set.h"

namespace kdsm::body {

double pose_limit_deg(const std::string& joint_name) {
  const std::string n = levelset::bare_joint_name(joint_name);
  auto side = [&](const char* part) { return n == std::string("Left") + part || n == std::string("Right") + part; };
  if (n == "Hips") return 10;
  if (n == "Spine") return 20;
  if (n == "Spine1" || n == "Spine2") return 15;
  if (n == "Neck" || n == "Head") return 20;
  if (side("Shoulder")) return 10;
  if (side("Arm") || side("ForeArm")) return 60;
  if (side("Hand")) return 30;
  if (side("UpLeg") || side("Leg")) return 30;
  if (side("Foot")) return 15;
  return 0;
}

Pose random_pose(const Skeleton& skeleton, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  Pose pose = Pose::rest(skeleton);
  for (size_t j = 0; j < skeleton.size(); ++j) {
    const double limit = pose_limit_deg(skeleton.names[j]) * M_PI / 180.0;
    // Draw all three angles even for unposed joints, so a joint's limit does not shift the
    // random stream of the others.
    const double x = unit(rng), y = unit(rng), z = unit(rng);
    if (limit == 0) continue;
    pose.local_rotations[j] = Eigen::AngleAxisd(limit * x, Eigen::Vector3d::UnitX()) *
                              Eigen::AngleAxisd(limit * y, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(limit * z, Eigen::Vector3d::UnitZ());
  }
  return pose;
}

}  // namespace kdsm::body
