#include "body/skeleton.h"

#include <unordered_set>

#include "base/error.h"

namespace kdsm::body {

int Skeleton::find(std::string_view name) const {
  for (size_t j = 0; j < names.size(); ++j) {
    if (names[j] == name) return int(j);
  }
  return -1;
}

Pose Pose::rest(const Skeleton& skeleton) {
  Pose pose;
  pose.local_rotations.assign(skeleton.size(), Eigen::Quaterniond::Identity());
  return pose;
}

void validate_skeleton(const Skeleton& s) {
  auto bad = [](const std::string& m) { throw Error("body", ErrorKind::kInput, m); };
  if (s.names.empty()) bad("the skeleton has no joints");
  if (s.parents.size() != s.names.size() || s.rest_local.size() != s.names.size()) {
    bad("skeleton arrays disagree: " + std::to_string(s.names.size()) + " names, " +
        std::to_string(s.parents.size()) + " parents, " +
        std::to_string(s.rest_local.size()) + " rest transforms");
  }
  std::unordered_set<std::string> seen;
  for (size_t j = 0; j < s.names.size(); ++j) {
    if (!seen.insert(s.names[j]).second) bad("joint name " + s.names[j] + " appears twice");
    if (s.parents[j] >= int(j) || s.parents[j] < -1) {
      bad("joint " + s.names[j] + " has parent " + std::to_string(s.parents[j]) +
          "; parents must come before their children");
    }
    if (!s.rest_local[j].matrix().allFinite()) {
      bad("rest transform of joint " + s.names[j] + " is not finite");
    }
  }
}

std::vector<Eigen::Affine3d> global_transforms(const Skeleton& skeleton, const Pose& pose) {
  const size_t n = skeleton.size();
  if (pose.local_rotations.size() != n) {
    throw Error("body", ErrorKind::kInput,
                "pose has " + std::to_string(pose.local_rotations.size()) +
                    " rotations for a skeleton of " + std::to_string(n) + " joints");
  }
  std::vector<Eigen::Affine3d> global(n);
  for (size_t j = 0; j < n; ++j) {
    const Eigen::Affine3d local = skeleton.rest_local[j] * pose.local_rotations[j].normalized();
    const int parent = skeleton.parents[j];
    global[j] = parent < 0 ? Eigen::Translation3d(pose.root_translation) * local
                           : global[size_t(parent)] * local;
  }
  return global;
}

void append_skinning_transforms(const Skeleton& skeleton, const Pose& pose,
                                std::vector<float>& out) {
  const std::vector<Eigen::Affine3d> posed = global_transforms(skeleton, pose);
  const std::vector<Eigen::Affine3d> rest = global_transforms(skeleton, Pose::rest(skeleton));
  for (size_t j = 0; j < posed.size(); ++j) {
    const Eigen::Matrix4d t = (posed[j] * rest[j].inverse()).matrix();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) out.push_back(float(t(r, c)));
    }
  }
}

std::string bare_joint_name(const std::string& name) {
  const size_t colon = name.rfind(':');
  return colon == std::string::npos ? name : name.substr(colon + 1);
}

}  // namespace kdsm::body
