// Method 2 (src/embed/method2.h) on the sample: anchors of the rest shirt on the mannequin,
// the self-test of DESIGN.md §6 (a GT made of the rest offsets in the skinned frames maps
// back to d = 0), and offsets that round-trip in a pose.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <random>

#include "dataset/pose_sampler.h"
#include "embed/method2.h"
#include "sample/mannequin.h"
#include "sample/tshirt.h"
#include "tests/vk_test_env.h"

namespace kdsm {
namespace {

// Base seed of the random cases; KDSM_TEST_SEED draws other inputs for a rerun.
uint64_t base_seed() {
  const char* s = std::getenv("KDSM_TEST_SEED");
  return s ? std::strtoull(s, nullptr, 10) : 20261225;
}

const kernels::Kernels& cpu() {
  static const kernels::Kernels k = kernels::make_kernels({kernels::Backend::kCpu});
  return k;
}

struct World {
  body::Body body;
  sample::Tshirt shirt;
  embed::SurfaceAnchors anchors;
  std::vector<float> rest_offsets;
};

const World& world() {
  static const World w = [] {
    World x;
    x.body = sample::make_mannequin();
    // The plain offset shirt (no ease): every vertex 2 cm out, an expectation worked by hand.
    sample::TshirtConfig plain;
    plain.hem_ease = plain.sleeve_ease = 0;
    x.shirt = sample::make_tshirt(plain, x.body);
    x.anchors = embed::make_anchors(x.body.mesh, x.shirt.vertices);
    x.rest_offsets = embed::uvn_offsets(x.body.mesh, x.body.mesh.vertices, x.anchors, x.shirt.vertices);
    return x;
  }();
  return w;
}

TEST(Method2, RestOffsetsPointOutOfTheBodyByTheShirtsOffset) {
  const World& w = world();
  // The plain shirt is the {φ = 2 cm} surface: each vertex lies along its anchor's normal, 2 cm out.
  // (φ is sampled on a grid and the shirt's vertices are relaxed along it: not exact.)
  double worst_n = 0, worst_t = 0, mean_n = 0;
  const size_t np = w.rest_offsets.size() / 3;
  for (size_t p = 0; p < np; ++p) {
    worst_n = std::max(worst_n, std::abs(double(w.rest_offsets[3 * p + 2]) - 0.02));
    mean_n += std::abs(double(w.rest_offsets[3 * p + 2]) - 0.02) / double(np);
    worst_t = std::max(worst_t, std::hypot(double(w.rest_offsets[3 * p]), double(w.rest_offsets[3 * p + 1])));
  }
  std::printf("rest offsets: |N − 2 cm| mean %.2f mm, max %.2f mm; tangential ≤ %.2f mm\n",
              1e3 * mean_n, 1e3 * worst_n, 1e3 * worst_t);
  EXPECT_LT(mean_n, 0.001);  // measured 0.4 mm
  EXPECT_LT(worst_n, 0.01);  // measured 5.8 mm (armpits and cuts)
  EXPECT_LT(worst_t, 0.01);  // measured 3.0 mm
  // And the rest pose maps the rest cloth to itself.
  const std::vector<float> back = embed::apply_uvn(w.body.mesh, w.body.mesh.vertices, w.anchors, w.rest_offsets);
  for (size_t i = 0; i < back.size(); ++i) ASSERT_NEAR(back[i], w.shirt.vertices[i], 1e-6);
}

TEST(Method2, GtOfSkinnedRestOffsetsGivesBackZeroDisplacement) {
  const World& w = world();
  dataset::PoseSampler sampler(w.body.skeleton, 31);
  double worst = 0;
  for (int i = 0; i < 5; ++i) {
    const std::vector<float> posed = embed::BodyPoser(w.body, cpu())(sampler.next().pose);
    const std::vector<float> gt = embed::apply_uvn(w.body.mesh, posed, w.anchors, w.rest_offsets);
    const embed::Method2Result r = embed::run_method2(w.body.mesh, posed, w.anchors, gt, w.shirt.vertices);
    for (size_t k = 0; k < r.d.size(); ++k) {
      worst = std::max(worst, double(std::abs(r.d[k])));
      ASSERT_NEAR(r.offsets[k], w.rest_offsets[k], 1e-6);
    }
  }
  std::printf("Method 2 self-test over 5 poses: max |d| %.3g cm\n", 1e2 * worst);
  EXPECT_LT(worst, 1e-6);  // 1e-4 cm
}

TEST(Method2, AnyPointRoundTripsThroughItsOffsetsInAPose) {
  const World& w = world();
  dataset::PoseSampler sampler(w.body.skeleton, 32);
  const std::vector<float> posed = embed::BodyPoser(w.body, cpu())(sampler.next().pose);
  std::vector<float> x = embed::apply_uvn(w.body.mesh, posed, w.anchors, w.rest_offsets);
  for (size_t k = 0; k < x.size(); ++k) x[k] += 0.01f * float((k * 7919) % 13) / 13.0f;  // moved
  const std::vector<float> o = embed::uvn_offsets(w.body.mesh, posed, w.anchors, x);
  const std::vector<float> back = embed::apply_uvn(w.body.mesh, posed, w.anchors, o);
  for (size_t k = 0; k < x.size(); ++k) ASSERT_NEAR(back[k], x[k], 1e-6);
}

// Texture-coordinate frames: on a flat sheet (z = 0, normal +z) whose texture is the plane
// rotated by φ, U must be ∂x/∂u = (cos φ, sin φ, 0) and V = N × U = ∂x/∂v, so a point at
// a·U + b·V + h·N from its anchor has offsets (a, b, h); edge frames give other offsets.
TEST(Method2, TextureCoordinatesSetTheFrame) {
  body::BodyMesh sheet;
  const int n = 8;
  const double phi = 0.6;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const float x = 0.05f * float(i), y = 0.05f * float(j);
      sheet.vertices.insert(sheet.vertices.end(), {x, y, 0.0f});
      sheet.texcoords.push_back(float(std::cos(phi) * x + std::sin(phi) * y));
      sheet.texcoords.push_back(float(-std::sin(phi) * x + std::cos(phi) * y));
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const uint32_t a = uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n) + 1, d = c + 1;
      sheet.triangles.insert(sheet.triangles.end(), {a, b, d, a, d, c});  // counter-clockwise from +z
    }
  }
  const Eigen::Vector3d u(std::cos(phi), std::sin(phi), 0), v(-std::sin(phi), std::cos(phi), 0), nz(0, 0, 1);
  std::vector<float> rest, moved;
  std::vector<Eigen::Vector3d> want;
  for (int k = 0; k < 20; ++k) {
    // Anchors inside the sheet, points above them; then moved in the plane.
    const Eigen::Vector3d c(0.08 + 0.012 * k, 0.3 - 0.01 * k, 0.0);
    const double h = 0.01 + 0.001 * k, a = 0.004 * std::sin(k), b = 0.004 * std::cos(3 * k);
    const Eigen::Vector3d p = c + h * nz, q = p + a * u + b * v;
    for (int i = 0; i < 3; ++i) rest.push_back(float(p[i])), moved.push_back(float(q[i]));
    want.emplace_back(a, b, h);
  }
  const embed::SurfaceAnchors anchors = embed::make_anchors(sheet, rest);
  const std::vector<float> o = embed::uvn_offsets(sheet, sheet.vertices, anchors, moved);
  for (size_t k = 0; k < want.size(); ++k) {
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(o[3 * k + size_t(i)], want[k][i], 1e-6) << "point " << k;
  }
  body::BodyMesh plain = sheet;
  plain.texcoords.clear();
  const std::vector<float> e = embed::uvn_offsets(plain, plain.vertices, anchors, moved);
  double differ = 0;
  for (size_t k = 0; k < e.size(); ++k) differ = std::max(differ, double(std::abs(e[k] - o[k])));
  EXPECT_GT(differ, 1e-3);
}

// The self-test with texture frames: the mannequin given planar texture coordinates.
TEST(Method2, SelfTestWithTextureFrames) {
  const World& w = world();
  body::Body textured = w.body;
  for (size_t b = 0; b < textured.mesh.num_vertices(); ++b) {
    const float* x = &textured.mesh.vertices[3 * b];
    textured.mesh.texcoords.push_back(x[0] + 0.3f * x[2]);
    textured.mesh.texcoords.push_back(x[1] - 0.2f * x[2]);
  }
  const embed::SurfaceAnchors anchors = embed::make_anchors(textured.mesh, w.shirt.vertices);
  const std::vector<float> rest = embed::uvn_offsets(textured.mesh, textured.mesh.vertices, anchors, w.shirt.vertices);
  dataset::PoseSampler sampler(w.body.skeleton, 33);
  double worst = 0, changed = 0;
  for (int i = 0; i < 3; ++i) {
    const std::vector<float> posed = embed::BodyPoser(textured, cpu())(sampler.next().pose);
    const std::vector<float> gt = embed::apply_uvn(textured.mesh, posed, anchors, rest);
    const embed::Method2Result r = embed::run_method2(textured.mesh, posed, anchors, gt, w.shirt.vertices);
    for (size_t k = 0; k < r.d.size(); ++k) worst = std::max(worst, double(std::abs(r.d[k])));
  }
  for (size_t k = 0; k < rest.size(); ++k) changed = std::max(changed, double(std::abs(rest[k] - w.rest_offsets[k])));
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(changed, 1e-3);  // the frames did change: U and V components differ from edge frames
}

// Method 2 on the anchors' region of the body (what generate and infer skin) is Method 2 on
// the whole body, bit for bit, with and without texture coordinates; the region is the part
// of the body the shirt's frames read, not all of it.
TEST(Method2, TheAnchorRegionGivesTheWholeBodysBits) {
  const World& w = world();
  body::Body textured = w.body;
  for (size_t b = 0; b < textured.mesh.num_vertices(); ++b) {
    const float* x = &textured.mesh.vertices[3 * b];
    textured.mesh.texcoords.push_back(x[0] - 0.4f * x[1]);
    textured.mesh.texcoords.push_back(x[2] + 0.1f * x[0]);
  }
  dataset::PoseSampler sampler(w.body.skeleton, 35);
  auto same = [](const std::vector<float>& a, const std::vector<float>& b, const char* what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(std::bit_cast<uint32_t>(a[i]), std::bit_cast<uint32_t>(b[i])) << what << ", value " << i;
    }
  };
  body::Body framed = w.body;  // no texture coordinates: the tangent field
  framed.mesh = embed::framed_body_mesh(w.body);
  ASSERT_EQ(framed.mesh.tangents.size(), 3 * framed.mesh.num_vertices());
  for (const body::Body* body : {&w.body, static_cast<const body::Body*>(&textured), static_cast<const body::Body*>(&framed)}) {
    const embed::SurfaceAnchors anchors = embed::make_anchors(body->mesh, w.shirt.vertices);
    const embed::AnchorRegion region = embed::anchor_region(body->mesh, anchors);
    EXPECT_GT(region.vertices.size(), 0u);
    EXPECT_LT(region.vertices.size(), body->mesh.num_vertices() * 3 / 4);
    EXPECT_EQ(region.mesh.num_vertices(), region.vertices.size());
    EXPECT_EQ(region.mesh.texcoords.size(), body->mesh.texcoords.empty() ? 0 : 2 * region.vertices.size());
    EXPECT_EQ(region.mesh.tangents.size(), body->mesh.tangents.empty() ? 0 : 3 * region.vertices.size());
    // Every triangle that touches a corner of an anchor's triangle is in the region.
    std::vector<uint8_t> corner(body->mesh.num_vertices(), 0);
    for (uint32_t t : anchors.triangle) {
      for (int k = 0; k < 3; ++k) corner[body->mesh.triangles[3 * t + uint32_t(k)]] = 1;
    }
    size_t touching = 0;
    for (size_t f = 0; f < body->mesh.num_triangles(); ++f) {
      const uint32_t* t = &body->mesh.triangles[3 * f];
      touching += corner[t[0]] || corner[t[1]] || corner[t[2]];
    }
    EXPECT_EQ(region.mesh.num_triangles(), touching);
    const std::vector<embed::AnchorFrame> rest_frames =
        embed::anchor_frames(region.mesh, region.mesh.vertices, region.anchors);
    embed::BodyPoser whole(*body, cpu()), part(*body, cpu(), region.vertices);
    for (int i = 0; i < 3; ++i) {
      const body::Pose pose = sampler.next().pose;
      const std::vector<float> posed = whole(pose), posed_part = part(pose);
      ASSERT_EQ(posed_part.size(), 3 * region.vertices.size());
      for (size_t v = 0; v < region.vertices.size(); ++v) {
        for (int c = 0; c < 3; ++c) {
          ASSERT_EQ(posed_part[3 * v + size_t(c)], posed[3 * size_t(region.vertices[v]) + size_t(c)]);
        }
      }
      // A ground truth off the body: the shirt moved out along the posed offsets, then jittered.
      std::vector<float> gt = embed::apply_uvn(body->mesh, posed, anchors, w.rest_offsets);
      for (size_t k = 0; k < gt.size(); ++k) gt[k] += 0.01f * std::sin(float(k) * 0.7f + float(i));
      const embed::Method2Result a = embed::run_method2(body->mesh, posed, anchors, gt, w.shirt.vertices);
      const embed::Method2Result b =
          embed::run_method2(region.mesh, posed_part, region.anchors, gt, w.shirt.vertices, &rest_frames);
      same(a.offsets, b.offsets, "offsets");
      same(a.um, b.um, "u^m");
      same(a.d, b.d, "d");
      same(embed::apply_uvn(body->mesh, posed, anchors, a.offsets),
           embed::apply_uvn(region.mesh, posed_part, region.anchors, a.offsets), "applied offsets");
    }
  }
}


// The baseline's frames on the mannequin (no texture coordinates) turn smoothly across the
// part of the body the shirt is anchored to: for two of its triangles sharing an edge, the
// angle between their rest U at their centroids, the second's carried onto the first's
// plane by the rotation between their normals. The first-edge fallback points U along an
// arbitrary edge of each triangle; the tangent field along the limb or up the torso.
TEST(Method2, TheBaselinesFramesTurnSmoothlyBetweenNeighbouringTriangles) {
  const World& w = world();
  const body::BodyMesh& bare = w.body.mesh;
  ASSERT_TRUE(bare.texcoords.empty());
  const body::BodyMesh framed = embed::framed_body_mesh(w.body);
  // The triangles around the anchored ones (those with a corner on one: the anchor region),
  // one anchor at each one's centroid.
  std::vector<uint8_t> corner(bare.num_vertices(), 0), used(bare.num_triangles(), 0);
  for (uint32_t t : w.anchors.triangle) {
    for (int c = 0; c < 3; ++c) corner[bare.triangles[3 * t + uint32_t(c)]] = 1;
  }
  for (uint32_t f = 0; f < bare.num_triangles(); ++f) {
    const uint32_t* t = &bare.triangles[3 * f];
    used[f] = corner[t[0]] || corner[t[1]] || corner[t[2]];
  }
  embed::SurfaceAnchors centroids;
  std::vector<uint32_t> slot(bare.num_triangles(), UINT32_MAX);
  for (uint32_t f = 0; f < bare.num_triangles(); ++f) {
    if (!used[f]) continue;
    slot[f] = uint32_t(centroids.triangle.size());
    centroids.triangle.push_back(f);
    for (int c = 0; c < 3; ++c) centroids.bary.push_back(1.0f / 3);
  }
  // Edges shared by two anchored triangles.
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> faces_of;
  for (uint32_t f = 0; f < bare.num_triangles(); ++f) {
    if (!used[f]) continue;
    for (int c = 0; c < 3; ++c) {
      faces_of[std::minmax(bare.triangles[3 * f + uint32_t(c)], bare.triangles[3 * f + uint32_t((c + 1) % 3)])].push_back(f);
    }
  }
  auto turns = [&](const body::BodyMesh& mesh) {
    const std::vector<embed::AnchorFrame> frames = embed::anchor_frames(mesh, mesh.vertices, centroids);
    std::vector<double> angles;
    for (const auto& [edge, faces] : faces_of) {
      if (faces.size() != 2) continue;
      const Eigen::Matrix3d& a = frames[slot[faces[0]]].uvn;
      const Eigen::Matrix3d& b = frames[slot[faces[1]]].uvn;
      // Rodrigues: the rotation about n_b × n_a taking n_b onto n_a, applied to U_b.
      const Eigen::Vector3d nb(b(0, 2), b(1, 2), b(2, 2)), na(a(0, 2), a(1, 2), a(2, 2)), ub(b(0, 0), b(1, 0), b(2, 0));
      const Eigen::Vector3d ua(a(0, 0), a(1, 0), a(2, 0)), axis = nb.cross(na);
      const double sine = axis.norm(), cosine = nb.dot(na);
      Eigen::Vector3d carried = ub;
      if (sine > 1e-12) {
        const Eigen::Vector3d k = axis / sine;
        carried = ub * cosine + k.cross(ub) * sine + k * k.dot(ub) * (1 - cosine);
      }
      angles.push_back(std::atan2(carried.cross(ua).norm(), carried.dot(ua)) * 180 / M_PI);
    }
    std::sort(angles.begin(), angles.end());
    return angles;
  };
  const std::vector<double> smooth = turns(framed), edges = turns(bare);
  ASSERT_GT(smooth.size(), 5000u);
  auto q = [](const std::vector<double>& a, double f) { return a[size_t(f * double(a.size() - 1))]; };
  const size_t sharp = size_t(smooth.end() - std::upper_bound(smooth.begin(), smooth.end(), 30.0));
  std::printf("U's turn between neighbouring anchored triangles (%zu pairs): tangent field median %.2f°, p99 %.2f°, "
              "max %.1f°, %zu over 30°; first edge median %.1f°, p99 %.1f°\n",
              smooth.size(), q(smooth, 0.5), q(smooth, 0.99), smooth.back(), sharp, q(edges, 0.5), q(edges, 0.99));
  EXPECT_LT(q(smooth, 0.5), 2.0);    // measured 0.10°
  EXPECT_LT(q(smooth, 0.99), 10.0);  // measured 5.6° (19.6° before the legs were turned up)
  EXPECT_GT(q(edges, 0.5), 30.0);  // the fallback the field replaces
}

// Method 2's frames on the Vulkan device (kernels/uvn.h) against the CPU's (run_method2), bit
// for bit: each of the three ways U is made (the first edge, texture coordinates, the tangent
// field), random poses and ground truth, the posed body from the host and where the body's
// LBS left it on the device, outputs poisoned first.
class Method2Conformance : public ::testing::Test {
 protected:
  void SetUp() override { KDSM_REQUIRE_VULKAN(); }
  void TearDown() override { test::expect_no_validation_messages(); }
};

TEST_F(Method2Conformance, DeviceFramesAreTheCpusBits) {
  const World& w = world();
  const kernels::Kernels device = kernels::make_kernels({kernels::Backend::kVulkan});
  ASSERT_TRUE(device.make_uvn) << "lavapipe has doubles in shaders";
  body::Body textured = w.body;
  std::mt19937 rng(base_seed() + 71);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  for (size_t b = 0; b < textured.mesh.num_vertices(); ++b) {
    const float* x = &textured.mesh.vertices[3 * b];
    textured.mesh.texcoords.push_back(x[0] - 0.4f * x[1] + 0.01f * unit(rng));
    textured.mesh.texcoords.push_back(x[2] + 0.1f * x[0]);
  }
  body::Body framed = w.body;
  framed.mesh = embed::framed_body_mesh(w.body);
  dataset::PoseSampler sampler(w.body.skeleton, base_seed() + 72);
  const size_t nb = 5, np = w.shirt.vertices.size() / 3;
  std::vector<body::Pose> poses;
  for (size_t b = 0; b < nb; ++b) poses.push_back(b == 0 ? body::Pose::rest(w.body.skeleton) : sampler.next().pose);
  std::vector<float> transforms;
  for (const body::Pose& pose : poses) body::append_skinning_transforms(w.body.skeleton, pose, transforms);
  std::normal_distribution<float> noise(0.0f, 0.02f);
  std::vector<std::vector<float>> gts(nb, w.shirt.vertices);
  for (std::vector<float>& g : gts) {
    for (float& x : g) x += noise(rng);
  }
  const std::vector<std::span<const float>> points(gts.begin(), gts.end());
  int rules_seen[3] = {0, 0, 0};  // first edge, texture coordinates, tangent field
  for (const body::Body* body : {&w.body, static_cast<const body::Body*>(&textured), static_cast<const body::Body*>(&framed)}) {
    const embed::AnchorRegion region = embed::anchor_region(body->mesh, embed::make_anchors(body->mesh, w.shirt.vertices));
    const std::vector<embed::AnchorFrame> rest = embed::anchor_frames(region.mesh, region.mesh.vertices, region.anchors);
    for (uint32_t t : region.anchors.triangle) {
      const std::array<double, 3> r = embed::tangent_rule(region.mesh, t);
      ++rules_seen[r[2] == 0 ? 0 : body->mesh.tangents.empty() ? 1 : 2];
    }
    // The region's own rig, skinned on the device and kept there.
    std::vector<uint32_t> joints;
    std::vector<float> weights;
    for (uint32_t v : region.vertices) {
      for (uint32_t k = 0; k < body::kBodyInfluences; ++k) {
        joints.push_back(body->mesh.joints[body::kBodyInfluences * v + k]);
        weights.push_back(body->mesh.weights[body::kBodyInfluences * v + k]);
      }
    }
    std::unique_ptr<kernels::LbsKernel> lbs = device.make_lbs();
    lbs->set_rig({region.mesh.vertices, joints, weights, body::kBodyInfluences, uint32_t(w.body.skeleton.size())});
    const size_t nv = region.vertices.size();
    std::vector<float> posed(nb * 3 * nv);
    lbs->run(transforms, {}, posed);
    std::unique_ptr<kernels::UvnKernel> uvn = device.make_uvn();
    embed::set_uvn_rig(*uvn, region.mesh, region.anchors, rest);
    for (bool resident : {false, true}) {
      std::vector<float> offsets(nb * 3 * np, NAN), um(nb * 3 * np, NAN);
      if (resident) {
        ASSERT_TRUE(lbs->keeps(nb));
        lbs->run_kept(transforms);
        uvn->run({{}, lbs->device_output()}, points, offsets, um);
      } else {
        uvn->run({posed, nullptr}, points, offsets, um);
      }
      for (size_t b = 0; b < nb; ++b) {
        const std::span<const float> body_b(posed.data() + b * 3 * nv, 3 * nv);
        const embed::Method2Result cpu_b = embed::run_method2(region.mesh, body_b, region.anchors, gts[b], w.shirt.vertices, &rest);
        for (size_t i = 0; i < 3 * np; ++i) {
          ASSERT_EQ(std::bit_cast<uint32_t>(offsets[b * 3 * np + i]), std::bit_cast<uint32_t>(cpu_b.offsets[i]))
              << "offset " << i << " of pose " << b << (resident ? ", body on the device" : "");
          ASSERT_EQ(std::bit_cast<uint32_t>(um[b * 3 * np + i]), std::bit_cast<uint32_t>(cpu_b.um[i]))
              << "u^m " << i << " of pose " << b << (resident ? ", body on the device" : "");
        }
      }
    }
    // Without offsets: only u^m comes back, the same bits.
    std::vector<float> um(nb * 3 * np, NAN), um_with(nb * 3 * np, NAN), offsets(nb * 3 * np, NAN);
    const kernels::KernelTally before = uvn->tally();
    uvn->run({posed, nullptr}, points, {}, um);
    const kernels::KernelTally alone = uvn->tally() - before;
    uvn->run({posed, nullptr}, points, offsets, um_with);
    const kernels::KernelTally both = uvn->tally() - before - alone;
    EXPECT_EQ(0, std::memcmp(um.data(), um_with.data(), um.size() * 4));
    EXPECT_EQ(alone.bytes_down, nb * 12 * np);
    EXPECT_EQ(both.bytes_down, 2 * nb * 12 * np);
    EXPECT_EQ(alone.submits, 1u);
  }
  EXPECT_GT(rules_seen[0], 100);
  EXPECT_GT(rules_seen[1], 100);
  EXPECT_GT(rules_seen[2], 100);
}

}  // namespace
}  // namespace kdsm
