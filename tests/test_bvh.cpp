// BVH import and retargeting (src/body/bvh_import.h).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "base/error.h"
#include "body/bvh_import.h"
#include "body/gltf_import.h"
#include "sample/mannequin.h"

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
  const body::Skeleton s = sample::mannequin_skeleton();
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
  const body::Skeleton s = sample::mannequin_skeleton();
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
  const body::Skeleton s = sample::mannequin_skeleton();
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

fs::path ybot_path() {
  const fs::path p = fs::path(__FILE__).parent_path() / ".." / ".." / "shared" / "assets" / "ybot.glb";
  return fs::exists(p) ? p : fs::path();
}

// The clip's own forward kinematics, written here from the channels (not BvhMotion::local):
// every joint's world rotation and position in frame f, in the file's units.
struct ClipPose {
  std::vector<Eigen::Matrix3d> rotation;
  std::vector<Eigen::Vector3d> position;
};
ClipPose clip_fk(const body::BvhMotion& m, size_t f) {
  ClipPose g;
  for (size_t b = 0; b < m.joints.size(); ++b) {
    const body::BvhJoint& j = m.joints[b];
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    Eigen::Vector3d at = j.offset;
    for (size_t c = 0; c < j.channels.size(); ++c) {
      const double v = m.frames[f][size_t(j.first_channel) + c];
      const char axis = j.channels[c][0];
      if (j.channels[c].find("position") != std::string::npos) {
        at[axis - 'X'] += v;
      } else {
        rot = rot * r(axis, v);
      }
    }
    if (j.parent < 0) {
      g.rotation.push_back(rot);
      g.position.push_back(at);
    } else {
      const size_t p = size_t(j.parent);
      g.rotation.push_back(g.rotation[p] * rot);
      g.position.push_back(g.position[p] + g.rotation[p] * at);
    }
  }
  return g;
}

double degrees_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / M_PI;
}

// A Mixamo-style clip of a skeleton: its joints' names and rest bones (in centimetres, the
// rest pose as the clip's zero frame), Mixamo's channel order (Z X Y), and `frames` frames of
// seeded swings of every joint, up to ±40° about each axis for limbs and ±15° elsewhere.
std::string mixamo_style_clip(const body::Skeleton& s, size_t frames, uint32_t seed) {
  const auto rest = body::global_transforms(s, body::Pose::rest(s));
  std::vector<std::vector<size_t>> children(s.size());
  for (size_t j = 0; j < s.size(); ++j) {
    if (s.parents[j] >= 0) children[size_t(s.parents[j])].push_back(j);
  }
  std::ostringstream h;
  std::vector<size_t> order;  // joints in the file's (depth-first) order
  auto write_joint = [&](auto& self, size_t j, int depth) -> void {
    const std::string pad(size_t(2 * depth), ' ');
    order.push_back(j);
    const Eigen::Vector3d off = s.parents[j] < 0 ? Eigen::Vector3d(100 * rest[j].translation())
                                                 : Eigen::Vector3d(100 * (rest[j].translation() -
                                                                          rest[size_t(s.parents[j])].translation()));
    h << pad << (s.parents[j] < 0 ? "ROOT " : "JOINT ") << s.names[j] << "\n" << pad << "{\n";
    h << pad << " OFFSET " << off.x() << " " << off.y() << " " << off.z() << "\n";
    h << pad << " CHANNELS " << (s.parents[j] < 0 ? "6 Xposition Yposition Zposition " : "3 ")
      << "Zrotation Xrotation Yrotation\n";
    for (size_t c : children[j]) self(self, c, depth + 1);
    if (children[j].empty()) h << pad << " End Site\n" << pad << " {\n" << pad << "  OFFSET 0 5 0\n" << pad << " }\n";
    h << pad << "}\n";
  };
  for (size_t j = 0; j < s.size(); ++j) {
    if (s.parents[j] < 0) write_joint(write_joint, j, 0);
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::vector<std::array<double, 6>> swing(s.size());  // amplitude and phase per axis
  for (size_t j = 0; j < s.size(); ++j) {
    const std::string n = body::bare_joint_name(s.names[j]);
    const bool limb = n.find("Arm") != std::string::npos || n.find("Leg") != std::string::npos;
    for (int a = 0; a < 3; ++a) swing[j][size_t(a)] = (limb ? 40 : 15) * unit(rng);
    for (int a = 3; a < 6; ++a) swing[j][size_t(a)] = M_PI * unit(rng);
  }
  h << "MOTION\nFrames: " << frames << "\nFrame Time: 0.0333333\n";
  for (size_t f = 0; f < frames; ++f) {
    const double t = 2 * M_PI * double(f) / double(frames);
    for (size_t j : order) {
      if (s.parents[j] < 0) h << 20 * std::sin(t) << " 0 " << 50 * t << " ";  // on top of the OFFSET
      for (int a = 0; a < 3; ++a) h << swing[j][size_t(a)] * std::sin(t + swing[j][size_t(3 + a)]) << " ";
    }
    h << "\n";
  }
  return "HIERARCHY\n" + h.str();
}

// Retargeting against the clip's own forward kinematics. A rest frame (every rotation zero)
// is appended to the clip, and its retargeted pose is the body's rest after the alignment.
// For every body bone (joint j → child c, both mapped, c's clip joint below j's) and frame:
// - the bone turns with its clip joint: its direction is the clip joint's world rotation
//   applied to its direction in the aligned rest (0.1°: the same rotation, rounding only);
// - where j has that one child and the clip's joint of c is its joint's own child, the bone
//   points along the clip's bone (0.1°) — the rest alignment, which a CMU walk's splayed
//   thighs need (without it the legs cross);
// - where the clip has joints between the two, along the clip's chord within the bends of
//   the joints between plus 0.1°.
void expect_bones_follow_the_clip(body::BvhMotion m, const body::Skeleton& s, const std::string& what) {
  m.frames.push_back(std::vector<double>(m.channels, 0.0));  // the clip's rest
  const size_t rest_frame = m.frames.size() - 1;
  const body::Animation a = body::retarget(m, s);
  ASSERT_EQ(a.frames.size(), m.frames.size());
  std::vector<int> source(s.size(), -1);
  for (size_t j = 0; j < s.size(); ++j) {
    for (size_t b = 0; b < m.joints.size(); ++b) {
      if (body::bare_joint_name(m.joints[b].name) == body::bare_joint_name(s.names[j])) source[j] = int(b);
    }
  }
  auto below = [&](int top, int b) {
    for (int x = m.joints[size_t(b)].parent; x >= 0; x = m.joints[size_t(x)].parent) {
      if (x == top) return true;
    }
    return false;
  };
  struct Bone {
    size_t j, c;
    bool only_child, direct;
  };
  std::vector<Bone> bones;
  for (size_t c = 0; c < s.size(); ++c) {
    const int j = s.parents[c];
    if (j < 0 || source[size_t(j)] < 0 || source[c] < 0 || !below(source[size_t(j)], source[c])) continue;
    const size_t siblings = size_t(std::count(s.parents.begin(), s.parents.end(), j));
    bones.push_back({size_t(j), c, siblings == 1, m.joints[size_t(source[c])].parent == source[size_t(j)]});
  }
  ASSERT_GE(bones.size(), 10u) << what;
  const auto aligned = body::global_transforms(s, a.frames[rest_frame]);
  const ClipPose clip_rest = clip_fk(m, rest_frame);
  size_t direct_checked = 0;
  double worst_follow = 0, worst_direct = 0;
  for (size_t f = 0; f < m.frames.size(); ++f) {
    const auto g = body::global_transforms(s, a.frames[f]);
    const ClipPose clip = clip_fk(m, f);
    for (const Bone& bone : bones) {
      const size_t sj = size_t(source[bone.j]), sc = size_t(source[bone.c]);
      const Eigen::Vector3d body_dir = g[bone.c].translation() - g[bone.j].translation();
      const Eigen::Vector3d rest_dir = aligned[bone.c].translation() - aligned[bone.j].translation();
      const Eigen::Vector3d turned = clip.rotation[sj] * clip_rest.rotation[sj].transpose() * rest_dir;
      const double follow = degrees_between(body_dir, turned);
      worst_follow = std::max(worst_follow, follow);
      EXPECT_LT(follow, 0.1) << what << ": " << s.names[bone.j] << " → " << s.names[bone.c] << ", frame " << f;
      if (!bone.only_child) continue;
      const Eigen::Vector3d clip_dir = clip.position[sc] - clip.position[sj];
      double slack = 0;  // the chord's turn against the top joint's, by the joints between
      if (!bone.direct) {
        const Eigen::Vector3d rest_chord = clip_rest.position[sc] - clip_rest.position[sj];
        slack = degrees_between(clip_dir, clip.rotation[sj] * clip_rest.rotation[sj].transpose() * rest_chord);
      }
      const double angle = degrees_between(body_dir, clip_dir);
      if (bone.direct) {
        worst_direct = std::max(worst_direct, angle);
        ++direct_checked;
      }
      EXPECT_LT(angle, slack + 0.1) << what << ": " << s.names[bone.j] << " → " << s.names[bone.c] << ", frame "
                                    << f << (bone.direct ? "" : " (a chain in the clip)");
    }
  }
  EXPECT_GE(direct_checked, 4 * m.frames.size()) << what;  // at least the thighs and shins
  std::cout << what << ": " << bones.size() << " bones, " << m.frames.size() << " frames; largest turn error "
            << worst_follow << "°, largest direct-bone angle " << worst_direct << "°\n";
}

const body::Body& ybot() {
  static const body::Body b = body::load_gltf(ybot_path());
  return b;
}

TEST(Bvh, RetargetedBonesPointWhereTheClipsBonesDo) {
  ASSERT_FALSE(cmu_path().empty()) << "../shared/assets/cmu_02_01_walk.bvh not found";
  ASSERT_FALSE(ybot_path().empty()) << "../shared/assets/ybot.glb not found";
  const body::BvhMotion walk = body::load_bvh(cmu_path());
  const body::Skeleton mannequin = sample::mannequin_skeleton();
  const body::BvhMotion mixamo = body::load_bvh(write("mixamo_style.bvh", mixamo_style_clip(ybot().skeleton, 40, 7)));
  ASSERT_EQ(mixamo.joints.size(), ybot().skeleton.size());
  expect_bones_follow_the_clip(walk, mannequin, "CMU walk on the mannequin");
  // And where it counts: the mannequin's feet are as far apart as the clip's in every frame
  // (the symptom was ~50 cm against the clip's ~6 cm), within 4 cm. The two
  // skeletons' legs differ by 3 cm in length and their hips by 4 mm in width.
  {
    const body::Animation a = body::retarget(walk, mannequin);
    const size_t lf = size_t(mannequin.find("LeftFoot")), rf = size_t(mannequin.find("RightFoot"));
    int clip_lf = -1, clip_rf = -1;
    for (size_t b = 0; b < walk.joints.size(); ++b) {
      if (walk.joints[b].name == "LeftFoot") clip_lf = int(b);
      if (walk.joints[b].name == "RightFoot") clip_rf = int(b);
    }
    ASSERT_GE(clip_lf, 0);
    ASSERT_GE(clip_rf, 0);
    double worst = 0, closest = 1e9;
    for (size_t f = 0; f < walk.frames.size(); ++f) {
      const auto g = body::global_transforms(mannequin, a.frames[f]);
      const ClipPose c = clip_fk(walk, f);
      const double body_gap = (g[lf].translation() - g[rf].translation()).norm();
      const double clip_gap = 0.01 * (c.position[size_t(clip_lf)] - c.position[size_t(clip_rf)]).norm();
      worst = std::max(worst, std::abs(body_gap - clip_gap));
      closest = std::min(closest, clip_gap);
      EXPECT_LT(std::abs(body_gap - clip_gap), 0.04) << "frame " << f << ": feet " << body_gap << " m apart, the clip's "
                                                      << clip_gap;
    }
    std::cout << "CMU walk on the mannequin: feet gap within " << worst << " m of the clip's (clip's closest "
              << closest << " m)\n";
  }
  expect_bones_follow_the_clip(walk, ybot().skeleton, "CMU walk on ybot");
  expect_bones_follow_the_clip(mixamo, mannequin, "Mixamo-style clip on the mannequin");
  expect_bones_follow_the_clip(mixamo, ybot().skeleton, "Mixamo-style clip on ybot");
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
  EXPECT_THROW(body::retarget(m, sample::mannequin_skeleton()), Error);
  body::RetargetConfig c;
  c.name_map = body::load_name_map(write("map.txt", "# bvh body\nRoot Hips\nTentacle LeftArm\n"));
  EXPECT_EQ(body::retarget(m, sample::mannequin_skeleton(), c).frames.size(), 2u);
  EXPECT_THROW(body::load_name_map(write("badmap.txt", "Root Hips extra\n")), Error);
}

}  // namespace
}  // namespace kdsm
