#include "sample/lbs_sample.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "base/error.h"
#include "kernels/morton.h"
#include "sample/mannequin.h"

namespace kdsm::sample {
namespace {

// Capsule radius and pose limit per joint of the mannequin's skeleton (body/mannequin.h).
struct JointSpec {
  const char* name;
  double radius;     // of the capsule from this joint to its first child
  double limit_deg;  // random pose rotation bound per axis
};

const std::vector<JointSpec>& joint_specs() {
  static const std::vector<JointSpec> specs = {
      {"Hips", 0.15, 10},         {"Spine", 0.14, 20},         {"Spine1", 0.14, 15},
      {"Spine2", 0.13, 15},       {"Neck", 0.05, 20},          {"Head", 0.09, 20},
      {"LeftShoulder", 0.06, 10}, {"LeftArm", 0.05, 60},       {"LeftForeArm", 0.04, 60},
      {"LeftHand", 0.03, 30},     {"RightShoulder", 0.06, 10}, {"RightArm", 0.05, 60},
      {"RightForeArm", 0.04, 60}, {"RightHand", 0.03, 30},     {"LeftUpLeg", 0.08, 30},
      {"LeftLeg", 0.055, 30},     {"LeftFoot", 0.04, 15},      {"RightUpLeg", 0.08, 30},
      {"RightLeg", 0.055, 30},    {"RightFoot", 0.04, 15},
  };
  return specs;
}

const JointSpec& spec_of(const std::string& name) {
  for (const JointSpec& s : joint_specs()) {
    if (name == s.name) return s;
  }
  throw Error("sample", ErrorKind::kInternal, "no capsule for joint " + name);
}

// Where a joint's capsule ends: its first child, or a fixed tip for leaves.
Eigen::Vector3d capsule_end(size_t j, const body::Skeleton& skeleton,
                            const std::vector<Eigen::Vector3d>& pos) {
  for (size_t c = j + 1; c < skeleton.size(); ++c) {
    if (skeleton.parents[c] == int(j)) return pos[c];
  }
  const std::string& name = skeleton.names[j];
  if (name == "Head") return pos[j] + Eigen::Vector3d(0, 0.06, 0);  // top at 1.75 m
  if (name.ends_with("Foot")) return pos[j] + Eigen::Vector3d(0, -0.03, 0.15);
  const double side = name.starts_with("Left") ? 1.0 : -1.0;
  return pos[j] + Eigen::Vector3d(side * 0.15, 0, 0);  // hands
}

double segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

// Orders the points along a Morton curve (2 mm cells), as the vertices of a lattice-built
// tet mesh are: neighbours in memory are neighbours in space and share joints.
void sort_spatially(LbsSample& s) {
  const size_t n = s.rest.size() / 3;
  const size_t k = s.influences;
  std::vector<std::pair<uint32_t, uint32_t>> keys(n);
  for (size_t v = 0; v < n; ++v) {
    uint32_t code = 0;
    for (int c = 0; c < 3; ++c) {
      const double cell = (s.rest[3 * v + c] + 1.0) / 0.002;  // the body lies in [-1, 1] m
      code |= kernels::morton_spread10(uint32_t(std::clamp(cell, 0.0, 1023.0))) << c;
    }
    keys[v] = {code, uint32_t(v)};
  }
  std::sort(keys.begin(), keys.end());
  LbsSample sorted;
  for (const auto& [code, v] : keys) {
    sorted.rest.insert(sorted.rest.end(), s.rest.begin() + 3 * v, s.rest.begin() + 3 * v + 3);
    sorted.joints.insert(sorted.joints.end(), s.joints.begin() + k * v, s.joints.begin() + k * (v + 1));
    sorted.weights.insert(sorted.weights.end(), s.weights.begin() + k * v,
                          s.weights.begin() + k * (v + 1));
  }
  s.rest = std::move(sorted.rest);
  s.joints = std::move(sorted.joints);
  s.weights = std::move(sorted.weights);
}

}  // namespace

body::Skeleton sample_skeleton() { return sample::mannequin_skeleton(); }

LbsSample make_lbs_sample(const LbsSampleConfig& config) {
  if (config.vertices == 0 || config.poses == 0 || config.influences == 0 ||
      config.influences > 8) {
    throw Error("sample", ErrorKind::kUsage,
                "need vertices ≥ 1, poses ≥ 1 and 1 ≤ influences ≤ 8");
  }
  LbsSample out;
  out.skeleton = sample_skeleton();
  out.influences = config.influences;
  const size_t j_count = out.skeleton.size();
  std::vector<JointSpec> specs;
  for (const std::string& name : out.skeleton.names) specs.push_back(spec_of(name));
  const std::vector<Eigen::Affine3d> rest = body::global_transforms(out.skeleton, body::Pose::rest(out.skeleton));
  std::vector<Eigen::Vector3d> pos(j_count), end(j_count);
  for (size_t j = 0; j < j_count; ++j) pos[j] = rest[j].translation();
  for (size_t j = 0; j < j_count; ++j) end[j] = capsule_end(j, out.skeleton, pos);

  std::mt19937_64 rng(config.seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  // Pick capsules by volume so points fill the body evenly.
  std::vector<double> volume(j_count);
  for (size_t j = 0; j < j_count; ++j) {
    const double r = specs[j].radius;
    volume[j] = M_PI * r * r * ((end[j] - pos[j]).norm() + 4.0 / 3.0 * r);
  }
  std::discrete_distribution<size_t> pick(volume.begin(), volume.end());

  const uint32_t k_count = config.influences;
  out.rest.reserve(size_t(config.vertices) * 3);
  std::vector<std::pair<double, uint32_t>> affinity(j_count);
  for (uint32_t v = 0; v < config.vertices; ++v) {
    const size_t j = pick(rng);
    const double r = specs[j].radius;
    Eigen::Vector3d p;
    do {  // rejection sampling inside the capsule around segment pos[j]–end[j]
      const Eigen::Vector3d box_lo = pos[j].cwiseMin(end[j]).array() - r;
      const Eigen::Vector3d box_hi = pos[j].cwiseMax(end[j]).array() + r;
      for (int c = 0; c < 3; ++c) {
        p[c] = box_lo[c] + (box_hi[c] - box_lo[c]) * 0.5 * (unit(rng) + 1.0);
      }
    } while (segment_distance(p, pos[j], end[j]) > r);
    for (int c = 0; c < 3; ++c) out.rest.push_back(float(p[c]));

    // Smooth weights: inverse fourth power of the distance to each bone, K largest kept.
    for (size_t b = 0; b < j_count; ++b) {
      const double d = segment_distance(p, pos[b], end[b]) + 0.02;
      affinity[b] = {1.0 / (d * d * d * d), uint32_t(b)};
    }
    std::partial_sort(affinity.begin(), affinity.begin() + k_count, affinity.end(),
                      [](const auto& a, const auto& b) { return a.first > b.first; });
    double sum = 0.0;
    for (uint32_t k = 0; k < k_count; ++k) sum += affinity[k].first;
    for (uint32_t k = 0; k < k_count; ++k) {
      out.joints.push_back(affinity[k].second);
      out.weights.push_back(float(affinity[k].first / sum));
    }
  }

  sort_spatially(out);

  out.transforms.reserve(size_t(config.poses) * j_count * 12);
  for (uint32_t b = 0; b < config.poses; ++b) {
    body::Pose pose = body::Pose::rest(out.skeleton);
    for (size_t j = 0; j < j_count; ++j) {
      const double limit = specs[j].limit_deg * M_PI / 180.0;
      pose.local_rotations[j] = Eigen::AngleAxisd(limit * unit(rng), Eigen::Vector3d::UnitX()) *
                                Eigen::AngleAxisd(limit * unit(rng), Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(limit * unit(rng), Eigen::Vector3d::UnitZ());
    }
    pose.root_translation = Eigen::Vector3d(0.05 * unit(rng), 0.0, 0.05 * unit(rng));
    body::append_skinning_transforms(out.skeleton, pose, out.transforms);
    out.poses.push_back(std::move(pose));
  }
  return out;
}

}  // namespace kdsm::sample
