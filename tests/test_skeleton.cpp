// Forward kinematics and skinning transforms (src/body/skeleton.h).
#include <gtest/gtest.h>

#include "base/error.h"
#include "body/skeleton.h"
#include "sample/mannequin.h"

namespace kdsm {
namespace {

body::Skeleton chain() {
  body::Skeleton s;
  s.names = {"root", "mid", "tip"};
  s.parents = {-1, 0, 1};
  s.rest_local = {Eigen::Affine3d(Eigen::Translation3d(0, 1, 0)),
                  Eigen::Affine3d(Eigen::Translation3d(1, 0, 0)),
                  Eigen::Affine3d(Eigen::Translation3d(1, 0, 0))};
  return s;
}

TEST(Skeleton, RestPoseGivesIdentitySkinningTransforms) {
  const body::Skeleton s = sample::mannequin_skeleton();
  std::vector<float> t;
  body::append_skinning_transforms(s, body::Pose::rest(s), t);
  ASSERT_EQ(t.size(), s.size() * 12);
  for (size_t j = 0; j < s.size(); ++j) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) EXPECT_NEAR(t[j * 12 + r * 4 + c], r == c ? 1.0f : 0.0f, 1e-6f);
    }
  }
}

TEST(Skeleton, RotatingAJointMovesItsDescendantsAboutIt) {
  const body::Skeleton s = chain();
  body::Pose pose = body::Pose::rest(s);
  pose.local_rotations[1] = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ());
  const auto g = body::global_transforms(s, pose);
  // mid sits at (1,1,0); tip, one unit along mid's x, swings to (1,2,0).
  EXPECT_TRUE(g[1].translation().isApprox(Eigen::Vector3d(1, 1, 0)));
  EXPECT_TRUE(g[2].translation().isApprox(Eigen::Vector3d(1, 2, 0)));
  std::vector<float> t;
  body::append_skinning_transforms(s, pose, t);
  // T_tip maps the tip's rest position (2,1,0) to its posed one (1,2,0).
  const Eigen::Vector3f rest_tip(2, 1, 0);
  const Eigen::Map<const Eigen::Matrix<float, 3, 4, Eigen::RowMajor>> tip(&t[24]);
  EXPECT_TRUE((tip.leftCols<3>() * rest_tip + tip.col(3)).isApprox(Eigen::Vector3f(1, 2, 0), 1e-6f));
  // The root is untouched.
  EXPECT_NEAR(t[0], 1.0f, 1e-7f);
}

TEST(Skeleton, RootTranslationMovesEverything) {
  const body::Skeleton s = chain();
  body::Pose pose = body::Pose::rest(s);
  pose.root_translation = Eigen::Vector3d(0, 0, 2);
  const auto g = body::global_transforms(s, pose);
  EXPECT_TRUE(g[2].translation().isApprox(Eigen::Vector3d(2, 1, 2)));
}

TEST(Skeleton, ValidationRejectsBrokenSkeletons) {
  body::Skeleton s = chain();
  s.parents[1] = 2;
  EXPECT_THROW(body::validate_skeleton(s), Error);
  s = chain();
  s.names[2] = "root";
  EXPECT_THROW(body::validate_skeleton(s), Error);
  s = chain();
  s.rest_local.pop_back();
  EXPECT_THROW(body::validate_skeleton(s), Error);
  EXPECT_THROW(body::global_transforms(chain(), body::Pose{}), Error);
}

}  // namespace
}  // namespace kdsm
