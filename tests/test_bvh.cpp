// BVH import and retargeting (src/body/bvh_import.h).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "body/bvh_import.h"
#include "body/mannequin.h"
#include "error.h"

namespace kdsm {
namespace {

namespace fs = std::filesystem;

fs::path write(const std::string& name, const std::string& text) {
  const fs::path dir = fs::temp_directory_path() / ("kdsm_test_bvh_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / name) << text;
  return dir / name;
}

std::string two_joint_bvh(const std::string& root, const std::string& arm, const std::string& order,
                          const std::string& frame1) {
  return "HIERARCHY\nROOT " + root + "\n{\n OFFSET 0 90 0\n CHANNELS 6 Xposition Yposition Zposition "
         "Zrotation Yrotation Xrotation\n JOINT " + arm + "\n {\n  OFFSET 20 50 0\n  CHANNELS 3 " + order +
         "\n  End Site\n  {\n   OFFSET 30 0 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n"
         "0 0 0 0 0 0 0 0 0\n" + frame1 + "\n";
}

Eigen::Matrix3d r(char axis, double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::Unit(axis - 'X')).toRotationMatrix();
}

TEST(Bvh, ChannelOrderIsHonoured) {
  // The same numbers under two channel orders give Rz·Rx and Rx·Rz.
  const body::BvhMotion zx = body::load_bvh(write("zx.bvh", two_joint_bvh("Hips", "LeftArm",
      "Zrotation Xrotation Yrotation", "10 0 0 0 0 0 90 90 0")));
  const body::BvhMotion xz = body::load_bvh(write("xz.bvh", two_joint_bvh("Hips", "LeftArm",
      "Xrotation Zrotation Yrotation", "10 0 0 0 0 0 90 90 0")));
  ASSERT_EQ(zx.joints.size(), 2u);
  EXPECT_EQ(zx.channels, 9u);
  EXPECT_DOUBLE_EQ(zx.frame_time, 0.5);
  EXPECT_TRUE(zx.local(1, 1).linear().isApprox(r('Z', 90) * r('X', 90)));
  EXPECT_TRUE(xz.local(1, 1).linear().isApprox(r('X', 90) * r('Z', 90)));
  EXPECT_FALSE(zx.local(1, 1).linear().isApprox(xz.local(1, 1).linear()));
  EXPECT_TRUE(zx.local(0, 1).translation().isApprox(Eigen::Vector3d(10, 90, 0)));  // OFFSET + position
  EXPECT_TRUE(zx.local(1, 1).translation().isApprox(Eigen::Vector3d(20, 50, 0)));
}

TEST(Bvh, MixamoNamesRetargetByBareName) {
  // 90° about z lowers nothing here: the left arm (+x) raised to +y.
  const body::BvhMotion m = body::load_bvh(write("mixamo.bvh", two_joint_bvh("mixamorig:Hips",
      "mixamorig:LeftArm", "Zrotation Yrotation Xrotation", "0 0 0 0 0 0 90 0 0")));
  const body::Skeleton s = body::mannequin_skeleton();
  const body::Animation a = body::retarget(m, s);
  ASSERT_EQ(a.frames.size(), 2u);
  const auto g = body::global_transforms(s, a.frames[1]);
  const Eigen::Vector3d shoulder = g[size_t(s.find("LeftArm"))].translation();
  const Eigen::Vector3d elbow = g[size_t(s.find("LeftForeArm"))].translation();
  EXPECT_TRUE((elbow - shoulder).normalized().isApprox(Eigen::Vector3d::UnitY(), 1e-9));
}

fs::path cmu_path() {
  const fs::path p = fs::path(__FILE__).parent_path() / ".." / ".." / "shared" / "assets" / "cmu_02_01_walk.bvh";
  return fs::exists(p) ? p : fs::path();
}

TEST(Bvh, CmuWalkParsesAndRetargetsOntoTheMannequin) {
  if (cmu_path().empty()) GTEST_SKIP() << "../shared/assets/cmu_02_01_walk.bvh not found";
  const body::BvhMotion m = body::load_bvh(cmu_path());
  EXPECT_EQ(m.joints.size(), 31u);
  EXPECT_EQ(m.frames.size(), 343u);
  EXPECT_EQ(m.channels, 6u + 30u * 3u);
  EXPECT_NEAR(m.frame_time, 1.0 / 120, 1e-5);
  const body::Skeleton s = body::mannequin_skeleton();
  const body::Animation a = body::retarget(m, s);
  ASSERT_EQ(a.frames.size(), 343u);
  double hand_drop = 1e9, thigh_swing = 0;
  for (const body::Pose& p : a.frames) {
    const auto g = body::global_transforms(s, p);
    // Walking, the arms hang: the hand is well below the shoulder (the T-pose has them level).
    hand_drop = std::min(hand_drop, g[size_t(s.find("LeftArm"))].translation().y() - g[size_t(s.find("LeftHand"))].translation().y());
    thigh_swing = std::max(thigh_swing, Eigen::AngleAxisd(p.local_rotations[size_t(s.find("LeftUpLeg"))]).angle() * 180 / M_PI);
  }
  EXPECT_GT(hand_drop, 0.3);
  EXPECT_GT(thigh_swing, 15.0);
  // The walk travels: over 2.9 s the root moves more than a metre.
  EXPECT_GT(a.frames.back().root_translation.norm(), 1.0);
  // The legs never cross: CMU's rest thighs splay ~20° outward where the mannequin's hang
  // straight, and without the rest-bone alignment the walk's thighs came inward by that
  // much, the feet crossing. The left foot stays on the left of the right one, across the
  // hips' own left–right axis, in every frame.
  const auto rest = body::global_transforms(s, body::Pose::rest(s));
  const size_t hips = size_t(s.find("Hips")), lf = size_t(s.find("LeftFoot")), rf = size_t(s.find("RightFoot"));
  const Eigen::Vector3d rest_side = (rest[lf].translation() - rest[rf].translation()).normalized();
  double narrowest = 1e9;
  for (const body::Pose& p : a.frames) {
    const auto g = body::global_transforms(s, p);
    const Eigen::Matrix3d turn = g[hips].linear() * rest[hips].linear().inverse();
    narrowest = std::min(narrowest, (g[lf].translation() - g[rf].translation()).dot(turn * rest_side));
  }
  EXPECT_GT(narrowest, 0.0) << "the feet cross";
}

// A thigh whose BVH rest bone splays 20.6° outward: the body's thigh (straight down at rest)
// takes the BVH bone's direction, splayed in the rest frame and straight down when the BVH
// turns its thigh in by that angle.
TEST(Bvh, BonesFollowTheBvhBonesDirectionWhereTheRestPosesDiffer) {
  const std::string text =
      "HIERARCHY\nROOT Hips\n{\n OFFSET 0 90 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
      " JOINT LeftUpLeg\n {\n  OFFSET 10 0 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n"
      "  JOINT LeftLeg\n  {\n   OFFSET 15 -40 0\n   CHANNELS 3 Zrotation Yrotation Xrotation\n"
      "   End Site\n   {\n    OFFSET 0 -40 0\n   }\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n"
      "0 0 0 0 0 0 0 0 0 0 0 0\n0 0 0 0 0 0 -20.556 0 0 0 0 0\n";
  const body::Skeleton s = body::mannequin_skeleton();
  const body::Animation a = body::retarget(body::load_bvh(write("splay.bvh", text)), s);
  ASSERT_EQ(a.frames.size(), 2u);
  const size_t hip = size_t(s.find("LeftUpLeg")), knee = size_t(s.find("LeftLeg"));
  const Eigen::Vector3d splayed = Eigen::Vector3d(15, -40, 0).normalized();
  for (size_t f = 0; f < 2; ++f) {
    const auto g = body::global_transforms(s, a.frames[f]);
    const Eigen::Vector3d thigh = (g[knee].translation() - g[hip].translation()).normalized();
    const Eigen::Vector3d want = f == 0 ? splayed : Eigen::Vector3d(-Eigen::Vector3d::UnitY());
    EXPECT_LT((thigh - want).norm(), 1e-4) << "frame " << f << ": " << thigh.transpose();
  }
}

void expect_bad(const std::string& name, const std::string& text, const std::string& needle) {
  const fs::path p = write(name, text);
  try {
    body::load_bvh(p);
    FAIL() << "loaded " << name;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find(name + ":"), std::string::npos) << e.what();  // file:line
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Bvh, BrokenFilesGiveAClearError) {
  const std::string good = two_joint_bvh("Hips", "LeftArm", "Zrotation Yrotation Xrotation", "0 0 0 0 0 0 1 2 3");
  expect_bad("short.bvh", good.substr(0, good.size() - 6), "claims 18 values (9 channels a frame), the file holds 15");
  // A claim past every integer type (2^100 frames) is refused in full; fuzz_bvh found its
  // conversion to an integer for this message undefined.
  std::string huge = good;
  huge.replace(huge.find("Frames: 2"), 9, "Frames: 1267650600228229401496703205376");
  expect_bad("huge.bvh", huge,
             "Frames: 1267650600228229401496703205376 claims 11408855402054064613470328848384 values "
             "(9 channels a frame)");
  expect_bad("channel.bvh", two_joint_bvh("Hips", "LeftArm", "Zrotation Yrotation Wrotation", "0 0 0 0 0 0 1 2 3"),
             "unknown channel Wrotation");
  expect_bad("nan.bvh", two_joint_bvh("Hips", "LeftArm", "Zrotation Yrotation Xrotation", "0 0 0 0 0 0 1 nan 3"),
             "finite number");
  expect_bad("nohier.bvh", "ROOT Hips {", "expected 'HIERARCHY'");
  expect_bad("wide.bvh", two_joint_bvh("Hips", "LeftArm", "Zrotation Yrotation Xrotation", "0 0 0 0 0 0 1 2 3 4"),
             "frame 1 has 10 values, the hierarchy has 9 channels");
  EXPECT_THROW(body::load_bvh(fs::temp_directory_path() / "kdsm_absent.bvh"), Error);
  // No joint name in common with the body, and a bad name map line.
  const body::BvhMotion m = body::load_bvh(write("alien.bvh", two_joint_bvh("Root", "Tentacle",
      "Zrotation Yrotation Xrotation", "0 0 0 0 0 0 1 2 3")));
  EXPECT_THROW(body::retarget(m, body::mannequin_skeleton()), Error);
  body::RetargetConfig c;
  c.name_map = body::load_name_map(write("map.txt", "# bvh body\nRoot Hips\nTentacle LeftArm\n"));
  EXPECT_EQ(body::retarget(m, body::mannequin_skeleton(), c).frames.size(), 2u);
  EXPECT_THROW(body::load_name_map(write("badmap.txt", "Root Hips extra\n")), Error);
}

}  // namespace
}  // namespace kdsm
