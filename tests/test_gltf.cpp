// glTF import (src/body/gltf_import.h) on ../shared/assets/ybot.glb (skipped when the
// shared assets are absent) and on malformed files made from it; glTF export
// (src/body/gltf_export.h) round-tripped through the import.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "base/error.h"
#include "body/gltf_export.h"
#include "body/gltf_import.h"
#include "kernels/lbs.h"
#include "sample/mannequin.h"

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

// A GLB whose one buffer has byteLength 0 while a BIN chunk follows: tinygltf 2.7 copies
// it through data.at(0) on an empty vector and throws std::out_of_range (found by
// fuzz_gltf). The importer answers with its own error, naming the file.
TEST(Gltf, ZeroLengthBufferBesideABinChunkIsRejected) {
  std::string json = R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":0}]})";
  json.resize((json.size() + 3) / 4 * 4, ' ');
  const std::string bin(8, '\0');
  std::string glb = "glTF";
  const auto u32 = [&glb](uint32_t v) {
    for (int b = 0; b < 4; ++b) glb.push_back(char((v >> (8 * b)) & 0xffu));
  };
  u32(2);
  u32(uint32_t(12 + 8 + json.size() + 8 + bin.size()));
  u32(uint32_t(json.size()));
  u32(0x4E4F534Au);  // "JSON"
  glb += json;
  u32(uint32_t(bin.size()));
  u32(0x004E4942u);  // "BIN\0"
  glb += bin;
  const fs::path file = scratch("zero_length_buffer.glb");
  std::ofstream(file, std::ios::binary).write(glb.data(), std::streamsize(glb.size()));
  expect_gltf_error(file, ErrorKind::kInput, "not a valid glTF 2.0 file");
}

// A float JOINTS_0 value far past any joint index (1e23, past size_t's range) is refused by
// name. fuzz_gltf found its conversion to an index undefined.
TEST(Gltf, JointIndexPastTheSkinIsRejected) {
  std::string json = tiny_gltf(true, kTriangle);
  const auto swap = [&json](const std::string& from, const std::string& to) {
    const size_t at = json.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    json.replace(at, from.size(), to);
  };
  // JOINTS_0 as float32 VEC4s, the first vertex's first joint 1e23.
  swap(R"({"byteLength":12,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAA"})",
       R"({"byteLength":48,"uri":"data:application/octet-stream;base64,FmipZQAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"})");
  swap(R"({"buffer":1,"byteLength":12})", R"({"buffer":1,"byteLength":48})");
  swap(R"({"bufferView":1,"componentType":5121,)", R"({"bufferView":1,"componentType":5126,)");
  const fs::path file = scratch("joint1e23.gltf");
  std::ofstream(file) << json;
  // The float32 nearest 1e23, in full (numpy: int(np.float32(1e23))).
  expect_gltf_error(file, ErrorKind::kInput, "vertex 0 names skin joint 99999997781963083612160 of 1");
}

// ---- Export: write_glb, read back with load_gltf ------------------------------------

const body::Body& mannequin() {
  static const body::Body b = sample::make_mannequin();
  return b;
}

// Index in `b` of each joint of `a`, matched by name (the importer orders joints by depth,
// so the round trip may permute them).
std::vector<size_t> joint_map(const body::Body& a, const body::Body& b) {
  EXPECT_EQ(a.skeleton.size(), b.skeleton.size());
  std::vector<size_t> map;
  for (const std::string& name : a.skeleton.names) {
    const int j = b.skeleton.find(name);
    EXPECT_GE(j, 0) << name;
    map.push_back(j < 0 ? 0 : size_t(j));
  }
  return map;
}

std::vector<float> skin(const body::Body& b, const body::Pose& pose) {
  std::vector<float> t;
  body::append_skinning_transforms(b.skeleton, pose, t);
  std::vector<float> out(b.mesh.vertices.size());
  kernels::lbs_cpu({b.mesh.vertices, b.mesh.joints, b.mesh.weights, body::kBodyInfluences,
                    uint32_t(b.skeleton.size())},
                   t, {}, out);
  return out;
}

// A seeded pose: every joint turned up to ~0.6 rad about a random axis, the root moved.
body::Pose random_pose(const body::Skeleton& s, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 0.35);
  body::Pose p = body::Pose::rest(s);
  for (Eigen::Quaterniond& q : p.local_rotations) {
    q = Eigen::Quaterniond(1.0, n(rng), n(rng), n(rng)).normalized();
  }
  p.root_translation = Eigen::Vector3d(n(rng), n(rng), n(rng));
  return p;
}

double max_abs_diff(const Eigen::Affine3d& x, const Eigen::Affine3d& y) {
  double d = 0.0;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) d = std::max(d, std::abs(x(r, c) - y(r, c)));
  }
  return d;
}

uint32_t u32_at(const std::string& bytes, size_t offset) {
  uint32_t v;
  std::memcpy(&v, bytes.data() + offset, 4);
  return v;
}

TEST(GltfExport, MannequinRoundTripsThroughTheImporter) {
  const body::Body& a = mannequin();
  const fs::path file = scratch("mannequin.glb");
  body::write_glb(file, a);
  EXPECT_FALSE(fs::exists(fs::path(file.string() + ".part")));
  const body::Body b = body::load_gltf(file);

  // Skeleton: names, parents and rest transforms (doubles in the JSON; 1e-6 is far above
  // the quaternion ↔ matrix round-off).
  const std::vector<size_t> map = joint_map(a, b);
  ASSERT_EQ(b.skeleton.size(), a.skeleton.size());
  for (size_t j = 0; j < a.skeleton.size(); ++j) {
    const int pa = a.skeleton.parents[j];
    EXPECT_EQ(b.skeleton.parents[map[j]], pa < 0 ? -1 : int(map[size_t(pa)]))
        << a.skeleton.names[j];
    EXPECT_LT(max_abs_diff(b.skeleton.rest_local[map[j]], a.skeleton.rest_local[j]), 1e-6)
        << a.skeleton.names[j];
  }

  // Mesh: the importer re-skins positions at the bind pose with the float inverse bind
  // matrices, G_j · float(G_j⁻¹) ≈ I, so positions agree to float round-off (~1e-7 m).
  ASSERT_EQ(b.mesh.num_vertices(), a.mesh.num_vertices());
  for (size_t i = 0; i < a.mesh.vertices.size(); ++i) {
    ASSERT_NEAR(b.mesh.vertices[i], a.mesh.vertices[i], 1e-6f) << i;
  }
  EXPECT_EQ(b.mesh.triangles, a.mesh.triangles);
  ASSERT_EQ(b.pieces.size(), 1u);
  EXPECT_EQ(b.pieces[0].name, "mannequin");
  EXPECT_TRUE(b.mesh.texcoords.empty());

  // Texture coordinates (TEXCOORD_0) round-trip where the body has them.
  body::Body textured = a;
  for (size_t v = 0; v < a.mesh.num_vertices(); ++v) {
    textured.mesh.texcoords.push_back(0.001f * float(v % 1000));
    textured.mesh.texcoords.push_back(1.0f - 0.002f * float(v % 500));
  }
  body::write_glb(file, textured);
  EXPECT_EQ(body::load_gltf(file).mesh.texcoords, textured.mesh.texcoords);

  // Influences: the same (joint, weight) set per vertex, weights to the importer's
  // renormalisation of float sums (1e-6).
  const uint32_t K = body::kBodyInfluences;
  for (size_t v = 0; v < a.mesh.num_vertices(); ++v) {
    std::vector<std::pair<uint32_t, float>> ia, ib;
    for (uint32_t k = 0; k < K; ++k) {
      if (a.mesh.weights[v * K + k] > 0)
        ia.emplace_back(uint32_t(map[a.mesh.joints[v * K + k]]), a.mesh.weights[v * K + k]);
      if (b.mesh.weights[v * K + k] > 0)
        ib.emplace_back(b.mesh.joints[v * K + k], b.mesh.weights[v * K + k]);
    }
    std::sort(ia.begin(), ia.end());
    std::sort(ib.begin(), ib.end());
    ASSERT_EQ(ia.size(), ib.size()) << v;
    for (size_t k = 0; k < ia.size(); ++k) {
      ASSERT_EQ(ia[k].first, ib[k].first) << v;
      ASSERT_NEAR(ia[k].second, ib[k].second, 1e-6f) << v;
    }
  }

  // Skinning a random pose through either body lands every vertex in the same place
  // (1e-5 m: float transforms and positions, ~1 m lever arms).
  std::mt19937 rng(7);
  for (int trial = 0; trial < 3; ++trial) {
    const body::Pose pa = random_pose(a.skeleton, rng);
    body::Pose pb = body::Pose::rest(b.skeleton);
    for (size_t j = 0; j < map.size(); ++j) pb.local_rotations[map[j]] = pa.local_rotations[j];
    pb.root_translation = pa.root_translation;
    const std::vector<float> va = skin(a, pa), vb = skin(b, pb);
    for (size_t i = 0; i < va.size(); ++i) ASSERT_NEAR(vb[i], va[i], 1e-5f) << trial << " " << i;
  }
}

TEST(GltfExport, GlbContainerHeaderAndChunksAreWellFormed) {
  const fs::path file = scratch("header.glb");
  body::write_glb(file, mannequin());
  std::ifstream in(file, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  // glTF 2.0 §4.4: 12-byte header (magic "glTF", version 2, total length), then a JSON
  // chunk and a BIN chunk, each 4-byte aligned.
  ASSERT_GE(bytes.size(), 28u);
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  EXPECT_EQ(u32_at(bytes, 4), 2u);
  EXPECT_EQ(u32_at(bytes, 8), bytes.size());
  const uint32_t json_length = u32_at(bytes, 12);
  EXPECT_EQ(u32_at(bytes, 16), 0x4E4F534Au);  // "JSON"
  EXPECT_EQ(json_length % 4, 0u);
  ASSERT_LE(20u + json_length + 8u, bytes.size());
  const std::string json = bytes.substr(20, json_length);
  const size_t bin = 20 + json_length;
  const uint32_t bin_length = u32_at(bytes, bin);
  EXPECT_EQ(u32_at(bytes, bin + 4), 0x004E4942u);  // "BIN\0"
  EXPECT_EQ(bin_length % 4, 0u);
  EXPECT_EQ(bin + 8 + bin_length, bytes.size());
  for (const char* needle : {"\"version\":\"2.0\"", "\"POSITION\"", "\"NORMAL\"", "\"JOINTS_1\"",
                             "\"WEIGHTS_1\"", "\"inverseBindMatrices\"", "\"min\"", "\"max\"",
                             "\"target\":34962", "\"target\":34963", "\"skin\":0"}) {
    EXPECT_NE(json.find(needle), std::string::npos) << needle;
  }
}

TEST(GltfExport, AnimationFramesRoundTrip) {
  body::Body a = mannequin();
  std::mt19937 rng(11);
  body::Animation anim;
  anim.name = "wave";
  for (int k = 0; k < 3; ++k) {
    anim.times.push_back(k / 30.0);
    anim.frames.push_back(random_pose(a.skeleton, rng));
  }
  a.animations.push_back(anim);
  const fs::path file = scratch("animated.glb");
  body::write_glb(file, a);
  const body::Body b = body::load_gltf(file);
  const std::vector<size_t> map = joint_map(a, b);
  ASSERT_EQ(b.animations.size(), 1u);
  const body::Animation& got = b.animations[0];
  EXPECT_EQ(got.name, "wave");
  ASSERT_EQ(got.frames.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(got.times[k], anim.times[k], 1e-7);  // float times
    // Rotations go out as float quaternions R_rest · q: 1e-6 per component, up to sign.
    for (size_t j = 0; j < map.size(); ++j) {
      const Eigen::Quaterniond qa = anim.frames[k].local_rotations[j];
      const Eigen::Quaterniond qb = got.frames[k].local_rotations[map[j]];
      const double sign = qa.dot(qb) < 0 ? -1.0 : 1.0;
      EXPECT_LT((qa.coeffs() - sign * qb.coeffs()).cwiseAbs().maxCoeff(), 1e-6)
          << "frame " << k << " " << a.skeleton.names[j];
    }
    // Root translation: rest offset + t in float (~1 m: 1e-6).
    EXPECT_LT(
        (got.frames[k].root_translation - anim.frames[k].root_translation).cwiseAbs().maxCoeff(),
        1e-6)
        << k;
  }
}

TEST(GltfExport, YbotRoundTripsWithItsAnimations) {
  // A real rig: rest transforms with rotations and the armature's scale baked into the
  // root, two skinned pieces merged into one primitive, keyframed animations.
  REQUIRE_YBOT();
  const body::Body& a = loaded_ybot();
  const fs::path file = scratch("ybot_again.glb");
  body::write_glb(file, a);
  const body::Body b = body::load_gltf(file);
  const std::vector<size_t> map = joint_map(a, b);
  ASSERT_EQ(b.skeleton.size(), a.skeleton.size());
  for (size_t j = 0; j < a.skeleton.size(); ++j) {
    EXPECT_LT(max_abs_diff(b.skeleton.rest_local[map[j]], a.skeleton.rest_local[j]), 1e-6)
        << a.skeleton.names[j];
  }
  ASSERT_EQ(b.mesh.num_vertices(), a.mesh.num_vertices());
  EXPECT_EQ(b.mesh.triangles, a.mesh.triangles);
  ASSERT_EQ(b.animations.size(), a.animations.size());
  for (size_t i = 0; i < a.animations.size(); ++i) {
    const body::Animation& x = a.animations[i];
    const body::Animation& y = b.animations[i];
    EXPECT_EQ(y.name, x.name);
    ASSERT_EQ(y.frames.size(), x.frames.size()) << x.name;
    // Every 10th frame, skinned through both bodies: the same surface (1e-5 m).
    for (size_t k = 0; k < x.frames.size(); k += 10) {
      EXPECT_LT((y.frames[k].root_translation - x.frames[k].root_translation).norm(), 1e-5)
          << x.name << " " << k;
      const std::vector<float> va = skin(a, x.frames[k]), vb = skin(b, y.frames[k]);
      for (size_t v = 0; v < va.size(); ++v)
        ASSERT_NEAR(vb[v], va[v], 1e-5f) << x.name << " " << k << " " << v;
    }
  }
}

TEST(GltfExport, UnwritablePathIsAnIoErrorNamingIt) {
  const fs::path file = scratch("no_such_folder") / "deeper" / "body.glb";
  try {
    body::write_glb(file, mannequin());
    FAIL() << "wrote " << file;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kIo) << e.what();
    EXPECT_EQ(e.stage(), "gltf") << e.what();
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(file.parent_path()));
}

}  // namespace
}  // namespace kdsm
