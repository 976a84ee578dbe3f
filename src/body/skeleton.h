#pragma once
// Skeleton, pose and forward kinematics (DESIGN.md §1).
//
// A pose θ gives every joint a local rotation applied in the joint's own frame after its
// rest transform, and the root a translation: L_j(θ) = R_j^rest-local · rot(q_j), with
// G_j = G_parent · L_j and, for roots, G_j = translate(t) · L_j. The skinning transform of
// joint j is T_j(θ) = G_j(θ) · G_j(rest)⁻¹, in metres, model frame (Y up, facing +Z).
#include <Eigen/Geometry>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace kdsm::body {

struct Skeleton {
  std::vector<std::string> names;
  std::vector<int> parents;                // -1 for a root; parents[j] < j
  std::vector<Eigen::Affine3d> rest_local;  // rest transform relative to the parent

  size_t size() const { return names.size(); }
  // Index of the joint with this name, or -1.
  int find(std::string_view name) const;
};

struct Pose {
  std::vector<Eigen::Quaterniond> local_rotations;  // one per joint, unit
  Eigen::Vector3d root_translation = Eigen::Vector3d::Zero();

  static Pose rest(const Skeleton& skeleton);
};

// Throws kdsm::Error (stage "body", kInput) unless names, parents and transforms agree in
// length, parents precede children and names are unique.
void validate_skeleton(const Skeleton& skeleton);

// G_j(θ) for every joint.
std::vector<Eigen::Affine3d> global_transforms(const Skeleton& skeleton, const Pose& pose);

// T_j(θ) = G_j(θ) G_j(rest)⁻¹ for every joint, as J×12 floats (3×4 row-major, the layout
// kernels/lbs.h takes), appended to `out`.
void append_skinning_transforms(const Skeleton& skeleton, const Pose& pose,
                                std::vector<float>& out);

// The name without a "namespace:" prefix ("mixamorig:LeftArm" → "LeftArm").
std::string bare_joint_name(const std::string& name);

}  // namespace kdsm::body
