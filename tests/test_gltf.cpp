// glTF import (src/body/gltf_import.h) on ../shared/assets/ybot.glb (skipped when the
// shared assets are absent) and on malformed files made from it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "body/gltf_import.h"
#include "error.h"
#include "lbs.h"

namespace kdsm {
namespace {

namespace fs = std::filesystem;

fs::path ybot_path() {
  for (const char* p : {"../shared/assets/ybot.glb", "../../shared/assets/ybot.glb",
                        "../../../shared/assets/ybot.glb"}) {
    if (fs::exists(p)) return fs::absolute(p);
  }
  const fs::path here = fs::path(__FILE__).parent_path();  // tests/ in the checkout
  const fs::path beside = here / ".." / ".." / "shared" / "assets" / "ybot.glb";
  return fs::exists(beside) ? fs::canonical(beside) : fs::path();
}

#define REQUIRE_YBOT()                                                           \
  const fs::path ybot = ybot_path();                                             \
  if (ybot.empty()) GTEST_SKIP() << "../shared/assets/ybot.glb not found"

const body::Body& loaded_ybot() {
  static const body::Body b = body::load_gltf(ybot_path());
  return b;
}

Eigen::Vector3d joint_position(const body::Body& b, const body::Pose& pose, const char* name) {
  const int j = b.skeleton.find(name);
  EXPECT_GE(j, 0) << name;
  return body::global_transforms(b.skeleton, pose)[size_t(j)].translation();
}

TEST(Gltf, YbotLoadsInMetresYUpWithItsJointNames) {
  REQUIRE_YBOT();
  const body::Body& b = loaded_ybot();
  EXPECT_EQ(b.skeleton.size(), 65u);
  EXPECT_GE(b.skeleton.find("mixamorig:Hips"), 0);
  EXPECT_GE(b.skeleton.find("mixamorig:LeftForeArm"), 0);
  ASSERT_EQ(b.pieces.size(), 2u);  // joints mesh and surface mesh
  EXPECT_EQ(b.mesh.num_vertices(), 12473u + 22961u);
  const auto box = body::bounds(b.mesh);
  const float height = box[4] - box[1];
  EXPECT_GT(height, 1.6f);  // a human in metres, not centimetres
  EXPECT_LT(height, 2.0f);
  EXPECT_NEAR(box[1], 0.0f, 0.05f);  // feet on the ground: Y is up
  // T-pose: arm span along X is about the height; depth along Z is small.
  EXPECT_GT(box[3] - box[0], 1.4f);
  EXPECT_LT(box[5] - box[2], 0.5f);
  // The head is above the hips, the left hand at +X (the character faces +Z).
  const body::Pose rest = body::Pose::rest(b.skeleton);
  EXPECT_GT(joint_position(b, rest, "mixamorig:Head").y(),
            joint_position(b, rest, "mixamorig:Hips").y() + 0.4);
  EXPECT_GT(joint_position(b, rest, "mixamorig:LeftHand").x(),
            joint_position(b, rest, "mixamorig:Hips").x() + 0.5);
  for (size_t v = 0; v < b.mesh.num_vertices(); ++v) {
    float sum = 0;
    for (uint32_t k = 0; k < body::kBodyInfluences; ++k) sum += b.mesh.weights[v * 8 + k];
    ASSERT_NEAR(sum, 1.0f, 1e-5f) << v;
  }
  std::printf("ybot: %zu vertices, %zu triangles, bounds x [%.3f, %.3f] y [%.3f, %.3f] z [%.3f, %.3f]\n",
              b.mesh.num_vertices(), b.mesh.num_triangles(), box[0], box[3], box[1], box[4], box[2], box[5]);
}

TEST(Gltf, SkinningTheRestMeshAtTheBindPoseReproducesIt) {
  REQUIRE_YBOT();
  const body::Body& b = loaded_ybot();
  // The skeleton's rest pose is the bind pose: every T_j(rest) is the identity, and LBS of
  // the rest mesh with them gives the rest mesh back.
  std::vector<float> t;
  body::append_skinning_transforms(b.skeleton, body::Pose::rest(b.skeleton), t);
  std::vector<float> out(b.mesh.vertices.size());
  kernels::lbs_cpu({b.mesh.vertices, b.mesh.joints, b.mesh.weights, 8, uint32_t(b.skeleton.size())},
                   t, {}, out);
  for (size_t i = 0; i < out.size(); ++i) ASSERT_NEAR(out[i], b.mesh.vertices[i], 1e-5f) << i;
}

TEST(Gltf, IdleAnimationMovesTheHandsAndKeepsTheFeetPlanted) {
  REQUIRE_YBOT();
  const body::Body& b = loaded_ybot();
  ASSERT_GE(b.animations.size(), 2u);
  const body::Animation& idle = b.animations[0];
  EXPECT_EQ(idle.name, "idle");
  ASSERT_EQ(idle.frames.size(), 61u);
  const body::Pose rest = body::Pose::rest(b.skeleton);
  const body::Pose& first = idle.frames[0];
  double hips_sway = 0.0;
  for (const body::Pose& frame : idle.frames) {
    for (const char* hand : {"mixamorig:LeftHand", "mixamorig:RightHand"}) {
      // Idle stands with the arms down: the hands are far from the T-pose.
      ASSERT_GT((joint_position(b, frame, hand) - joint_position(b, rest, hand)).norm(), 0.3)
          << hand;
    }
    // The feet stay planted (within 2 cm of where they stand in frame 0, on the ground)
    // while the hips sway: the root translation and rotations compose correctly.
    for (const char* foot : {"mixamorig:LeftFoot", "mixamorig:RightFoot"}) {
      const Eigen::Vector3d p = joint_position(b, frame, foot);
      ASSERT_LT((p - joint_position(b, first, foot)).norm(), 0.02) << foot;
      ASSERT_NEAR(p.y(), joint_position(b, rest, foot).y(), 0.02) << foot;
    }
    hips_sway = std::max(hips_sway, (joint_position(b, frame, "mixamorig:Hips") -
                                     joint_position(b, first, "mixamorig:Hips")).norm());
  }
  EXPECT_GT(hips_sway, 0.03);
}

// ---- Malformed files: one clear error naming the file, never a crash ----------------

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("kdsm_test_gltf_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

void expect_gltf_error(const fs::path& file, ErrorKind kind, const std::string& needle) {
  try {
    body::load_gltf(file);
    FAIL() << "loaded " << file;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), kind) << e.what();
    EXPECT_NE(std::string(e.what()).find(file.filename().string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Gltf, TruncatedGlbIsRejected) {
  REQUIRE_YBOT();
  std::ifstream in(ybot, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  for (size_t keep : {size_t(10), size_t(5000), bytes.size() / 2, bytes.size() - 100}) {
    const fs::path cut = scratch("cut" + std::to_string(keep) + ".glb");
    std::ofstream(cut, std::ios::binary).write(bytes.data(), std::streamsize(keep));
    expect_gltf_error(cut, ErrorKind::kInput, "");
  }
}

// A minimal .gltf with one triangle; `skin` and `positions` vary per test.
std::string tiny_gltf(bool with_skin, const std::string& positions_b64) {
  std::string s = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],
  "nodes":[{"name":"root"},{"mesh":0)";
  if (with_skin) s += R"(,"skin":0)";
  s += R"(}],
  "meshes":[{"name":"tri","primitives":[{"attributes":{"POSITION":0,"JOINTS_0":1,"WEIGHTS_0":2}}]}],
  "buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)" + positions_b64 + R"("},
             {"byteLength":12,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAA"},
             {"byteLength":48,"uri":"data:application/octet-stream;base64,AACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAAAA"}],
  "bufferViews":[{"buffer":0,"byteLength":36},{"buffer":1,"byteLength":12},{"buffer":2,"byteLength":48}],
  "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},
               {"bufferView":1,"componentType":5121,"count":3,"type":"VEC4"},
               {"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"}])";
  if (with_skin) s += R"(,"skins":[{"joints":[0]}])";
  return s + "}";
}

// (0,0,0) (1,0,0) (0,1,0) as float32, base64.
const char* kTriangle = "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";
// The same with the first x replaced by NaN (0x7fc00000).
const char* kNaNTriangle = "AADAfwAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";

TEST(Gltf, TinySkinnedTriangleLoads) {
  const fs::path file = scratch("ok.gltf");
  std::ofstream(file) << tiny_gltf(true, kTriangle);
  const body::Body b = body::load_gltf(file);
  EXPECT_EQ(b.mesh.num_triangles(), 1u);
  EXPECT_EQ(b.skeleton.names, std::vector<std::string>({"root"}));
  EXPECT_FLOAT_EQ(b.mesh.vertices[3], 1.0f);
}

TEST(Gltf, MissingSkinNaNPositionsAndMissingFilesAreRejected) {
  const fs::path no_skin = scratch("noskin.gltf");
  std::ofstream(no_skin) << tiny_gltf(false, kTriangle);
  expect_gltf_error(no_skin, ErrorKind::kInput, "no skin");
  const fs::path nan = scratch("nan.gltf");
  std::ofstream(nan) << tiny_gltf(true, kNaNTriangle);
  expect_gltf_error(nan, ErrorKind::kInput, "not finite");
  const fs::path garbage = scratch("garbage.glb");
  std::ofstream(garbage) << "this is not a glb";
  expect_gltf_error(garbage, ErrorKind::kInput, "not a valid glTF");
  expect_gltf_error(scratch("absent.glb"), ErrorKind::kIo, "no such file");
}

}  // namespace
}  // namespace kdsm
