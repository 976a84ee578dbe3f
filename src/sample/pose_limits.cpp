#include "sample/pose_limits.h"

namespace kdsm::sample {

std::vector<JointLimit> upper_body_limits(bool wrists) {
  std::vector<JointLimit> l = {
      {"Spine", {-10, -15, -10}, {25, 15, 10}},
      {"Spine1", {-10, -15, -10}, {25, 15, 10}},
      {"Spine2", {-10, -15, -10}, {25, 15, 10}},
      {"Neck", {-15, -15, -15}, {15, 15, 15}},
      {"LeftShoulder", {0, -10, -10}, {0, 10, 10}},
      {"RightShoulder", {0, -10, -10}, {0, 10, 10}},
      {"LeftArm", {-45, -90, -80}, {45, 30, 40}},
      {"RightArm", {-45, -30, -40}, {45, 90, 80}},
      {"LeftForeArm", {-30, -140, 0}, {30, 0, 0}},
      {"RightForeArm", {-30, 0, 0}, {30, 140, 0}},
  };
  if (wrists) {
    l.push_back({"LeftHand", {0, -20, -30}, {0, 20, 30}});
    l.push_back({"RightHand", {0, -20, -30}, {0, 20, 30}});
  }
  return l;
}

}  // namespace kdsm::sample
