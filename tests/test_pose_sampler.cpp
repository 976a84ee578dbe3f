// The pose sampler and the network's 90-number input (src/dataset/pose_sampler.h).
#include <gtest/gtest.h>

#include <filesystem>

#include "base/error.h"
#include "body/gltf_import.h"
#include "dataset/pose_sampler.h"
#include "sample/mannequin.h"

namespace kdsm {
namespace {

TEST(PoseSampler, SameSeedSamePosesAndLimitsRespected) {
  const body::Skeleton s = sample::mannequin_skeleton();
  dataset::PoseSampler a(s, 7), b(s, 7), c(s, 8);
  bool differs = false;
  for (int i = 0; i < 200; ++i) {
    const dataset::PoseSample x = a.next(), y = b.next(), z = c.next();
    for (size_t j = 0; j < s.size(); ++j) {
      ASSERT_TRUE(x.pose.local_rotations[j].coeffs() == y.pose.local_rotations[j].coeffs());
      differs = differs || !x.pose.local_rotations[j].isApprox(z.pose.local_rotations[j]);
    }
    for (size_t l = 0; l < a.limits().size(); ++l) {
      for (int k = 0; k < 3; ++k) {
        ASSERT_GE(x.angles_deg[l][size_t(k)], a.limits()[l].min_deg[size_t(k)]);
        ASSERT_LE(x.angles_deg[l][size_t(k)], a.limits()[l].max_deg[size_t(k)]);
      }
      // The pose is those angles, each quaternion coefficient rounded to float (so that a
      // float32 rotations.npy holds it exactly).
      const int j = a.joints()[l];
      const Eigen::Quaterniond& q = x.pose.local_rotations[size_t(j)];
      ASSERT_TRUE(q.isApprox(a.local_rotation(j, x.angles_deg[l]), 1e-7));
      for (int c = 0; c < 4; ++c) {
        volatile float f = float(q.coeffs()[c]);  // volatile: the rounding must happen
        ASSERT_EQ(q.coeffs()[c], double(f));
      }
    }
    // Legs, hips and head stay at rest.
    for (const char* still : {"Hips", "LeftUpLeg", "RightLeg", "Head"}) {
      ASSERT_TRUE(x.pose.local_rotations[size_t(s.find(still))].isApprox(Eigen::Quaterniond::Identity()));
    }
  }
  EXPECT_TRUE(differs);
}

TEST(PoseSampler, ElbowsBendWithinTheirRangeOnly) {
  const body::Skeleton s = sample::mannequin_skeleton();
  dataset::PoseSampler sampler(s, 3);
  double widest = 0.0;
  for (int i = 0; i < 500; ++i) {
    const auto g = body::global_transforms(s, sampler.next().pose);
    for (const char* side : {"Left", "Right"}) {
      const std::string p(side);
      const Eigen::Vector3d shoulder = g[size_t(s.find(p + "Arm"))].translation();
      const Eigen::Vector3d elbow = g[size_t(s.find(p + "ForeArm"))].translation();
      const Eigen::Vector3d wrist = g[size_t(s.find(p + "Hand"))].translation();
      const double bend = std::acos(std::clamp((elbow - shoulder).normalized().dot((wrist - elbow).normalized()), -1.0, 1.0)) * 180 / M_PI;
      widest = std::max(widest, bend);
      ASSERT_LE(bend, 140.0 + 1e-6) << side;
    }
  }
  EXPECT_GT(widest, 100.0);  // the range is used
}

TEST(NetworkInput, RestPoseIsTenIdentitiesAndPosesGiveRotations) {
  const body::Skeleton s = sample::mannequin_skeleton();
  const std::array<float, 90> rest = dataset::network_input(s, body::Pose::rest(s));
  for (int j = 0; j < 10; ++j) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(rest[size_t(j * 9 + r * 3 + c)], r == c ? 1.0f : 0.0f, 1e-6f);
    }
  }
  dataset::PoseSampler sampler(s, 11);
  const body::Pose pose = sampler.next().pose;
  const std::array<float, 90> x = dataset::network_input(s, pose);
  for (int j = 0; j < 10; ++j) {
    const Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>> m(&x[size_t(j * 9)]);
    EXPECT_TRUE((m * m.transpose()).isApprox(Eigen::Matrix3f::Identity(), 1e-5f)) << j;
    EXPECT_NEAR(m.determinant(), 1.0f, 1e-5f);
  }
  // Entry order: the LeftArm block (index 5) is the LeftArm joint's skinning rotation.
  std::vector<float> t;
  body::append_skinning_transforms(s, pose, t);
  const size_t arm = size_t(s.find("LeftArm"));
  EXPECT_FLOAT_EQ(x[5 * 9 + 1], t[arm * 12 + 1]);
}

TEST(PoseSampler, WorksOnYbotAndRejectsSkeletonsWithoutTheJoints) {
  const std::filesystem::path ybot =
      std::filesystem::path(__FILE__).parent_path() / ".." / ".." / "shared" / "assets" / "ybot.glb";
  if (std::filesystem::exists(ybot)) {
    const body::Body b = body::load_gltf(ybot);
    dataset::PoseSampler sampler(b.skeleton, 1);
    const std::array<float, 90> x = dataset::network_input(b.skeleton, sampler.next().pose);
    for (int j = 0; j < 10; ++j) {
      const Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>> m(&x[size_t(j * 9)]);
      EXPECT_NEAR(m.determinant(), 1.0f, 1e-4f) << j;  // the 0.01 armature scale cancels
    }
  }
  body::Skeleton tiny;
  tiny.names = {"root"};
  tiny.parents = {-1};
  tiny.rest_local = {Eigen::Affine3d::Identity()};
  EXPECT_THROW(dataset::PoseSampler(tiny, 1), Error);
  EXPECT_THROW(dataset::network_input(tiny, body::Pose::rest(tiny)), Error);
}

}  // namespace
}  // namespace kdsm
