#include "dataset/pose_sampler.h"

#include <cmath>

#include "base/error.h"
#include "body/skeleton.h"
#include "io/npy.h"

namespace kdsm::dataset {
namespace {

int find_bare(const body::Skeleton& s, const std::string& name) {
  for (size_t j = 0; j < s.size(); ++j) {
    if (body::bare_joint_name(s.names[j]) == name) return int(j);
  }
  return -1;
}

constexpr double kDeg = M_PI / 180.0;

}  // namespace

const std::array<const char*, 10> kNetworkJoints = {
    "Spine", "Spine1", "Spine2", "Neck", "LeftShoulder", "LeftArm", "LeftForeArm",
    "RightShoulder", "RightArm", "RightForeArm"};

PoseSampler::PoseSampler(const body::Skeleton& skeleton, uint64_t seed, bool wrists)
    : skeleton_(skeleton), limits_(sample::upper_body_limits(wrists)), rng_(seed) {
  const std::vector<Eigen::Affine3d> g = body::global_transforms(skeleton, body::Pose::rest(skeleton));
  for (const Eigen::Affine3d& t : g) {
    // The rotation part without scale (armature scale), as a unit quaternion.
    Eigen::Matrix3d r, s;
    t.computeRotationScaling(&r, &s);
    rest_global_.emplace_back(r);
  }
  for (const sample::JointLimit& l : limits_) {
    const int j = find_bare(skeleton, l.joint);
    if (j < 0) {
      throw Error("poses", ErrorKind::kInput, std::string("the skeleton has no joint ") + l.joint +
                                                  " (the pose sampler needs the upper-body joints)");
    }
    joints_.push_back(j);
  }
}

Eigen::Quaterniond PoseSampler::local_rotation(int j, const std::array<double, 3>& a) const {
  const Eigen::Quaterniond world = Eigen::AngleAxisd(a[2] * kDeg, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(a[1] * kDeg, Eigen::Vector3d::UnitY()) *
                                   Eigen::AngleAxisd(a[0] * kDeg, Eigen::Vector3d::UnitX());
  const Eigen::Quaterniond& rest = rest_global_[size_t(j)];
  return (rest.conjugate() * world * rest).normalized();
}

PoseSample PoseSampler::next() {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  PoseSample out;
  out.pose = body::Pose::rest(skeleton_);
  for (size_t i = 0; i < limits_.size(); ++i) {
    std::array<double, 3> a;
    for (int c = 0; c < 3; ++c) {
      a[size_t(c)] = limits_[i].min_deg[size_t(c)] +
                     unit(rng_) * (limits_[i].max_deg[size_t(c)] - limits_[i].min_deg[size_t(c)]);
    }
    // Rounded to float: rotations.npy (float32) then holds the pose exactly, and a dataset
    // regenerated from it reproduces the sampled one bit for bit.
    // (Through a volatile float: GCC 12 at -O3 dropped a plain double → float → double.)
    const Eigen::Quaterniond q = local_rotation(joints_[i], a);
    Eigen::Quaterniond& r = out.pose.local_rotations[size_t(joints_[i])];
    for (int c = 0; c < 4; ++c) {
      volatile float f = float(q.coeffs()[c]);
      r.coeffs()[c] = double(f);
    }
    out.angles_deg.push_back(a);
  }
  return out;
}

std::array<float, 90> network_input(const body::Skeleton& skeleton, const body::Pose& pose) {
  std::vector<float> t;
  body::append_skinning_transforms(skeleton, pose, t);
  std::array<float, 90> out{};
  for (size_t i = 0; i < kNetworkJoints.size(); ++i) {
    const int j = find_bare(skeleton, kNetworkJoints[i]);
    if (j < 0) throw Error("poses", ErrorKind::kInput, std::string("the skeleton has no joint ") + kNetworkJoints[i]);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) out[i * 9 + size_t(r * 3 + c)] = t[size_t(j) * 12 + size_t(r * 4 + c)];
    }
  }
  return out;
}

// Poses from an N×J×4 rotations .npy. A pose with a non-finite quaternion, or one off unit
// length by more than 1e-3, is kept as the rest pose with its reason in `error` (it fails
// alone; the run goes on).
std::vector<body::Pose> read_pose_rotations(const std::filesystem::path& path, const body::Skeleton& skeleton,
                                            std::vector<std::string>& error) {
  const io::NpyArray a = io::read_npy_f32(path);
  const size_t nj = skeleton.size();
  if (a.shape.size() != 3 || a.shape[2] != 4 || a.shape[1] != nj || a.shape[0] == 0) {
    std::string dims;
    for (size_t d : a.shape) dims += (dims.empty() ? "" : "×") + std::to_string(d);
    throw Error("poses", ErrorKind::kInput,
                path.string() + ": poses of shape " + dims + "; expected N×" + std::to_string(nj) +
                    "×4 (the skeleton's joints, quaternions w, x, y, z)");
  }
  std::vector<body::Pose> poses(a.shape[0], body::Pose::rest(skeleton));
  error.assign(poses.size(), "");
  for (size_t p = 0; p < poses.size(); ++p) {
    for (size_t j = 0; j < nj && error[p].empty(); ++j) {
      const float* q = &a.data[(p * nj + j) * 4];
      const double norm = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] + double(q[3]) * q[3]);
      if (!std::isfinite(norm) || std::abs(norm - 1) > 1e-3) {
        error[p] = path.filename().string() + ": pose " + std::to_string(p) + " joint " + skeleton.names[j] +
                   (std::isfinite(norm) ? " is not a unit quaternion" : " is not finite");
      }
    }
    if (!error[p].empty()) continue;
    for (size_t j = 0; j < nj; ++j) {
      const float* q = &a.data[(p * nj + j) * 4];
      // Taken exactly when unit to float precision (kdsm's own files: a regenerated dataset
      // reproduces the original bit for bit), else normalised.
      Eigen::Quaterniond r(q[0], q[1], q[2], q[3]);
      if (std::abs(r.norm() - 1) > 1e-6) r.normalize();
      poses[p].local_rotations[j] = r;
    }
  }
  return poses;
}

}  // namespace kdsm::dataset
