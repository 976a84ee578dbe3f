// Inference back to world space (net/infer.h) without a network: the ground truth's own
// d images (and, for the baseline, its UVN offset images) fed through decode → embed → skin
// give the ground truth back, up to the image round trip; and the capped volume
// (eval/volume.h) of shapes whose volume is known.
#include <gtest/gtest.h>

#include <cmath>

#include "cloth/drape.h"
#include "cloth/pixel_image.h"
#include "cloth/tshirt.h"
#include "dataset/pose_sampler.h"
#include "embed/methods.h"
#include "error.h"
#include "eval/volume.h"
#include "kdsm_fixture.h"
#include "net/infer.h"

namespace kdsm {
namespace {

double distance(std::span<const float> a, std::span<const float> b, size_t p) {
  return std::hypot(a[3 * p] - b[3 * p], a[3 * p + 1] - b[3 * p + 1], a[3 * p + 2] - b[3 * p + 2]);
}

struct World {
  net::DatasetWorld w;
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> gt;
  World() {
    w.kdsm = test::mannequin_kdsm_model();
    const cloth::Tshirt shirt = cloth::make_tshirt({}, w.kdsm.body);
    w.rest_cloth = shirt.vertices;
    w.triangles = shirt.triangles;
    const cloth::DrapeRig drape(w.kdsm, w.rest_cloth, w.triangles);
    dataset::PoseSampler sampler(w.kdsm.body.skeleton, 31);
    for (int i = 0; i < 4; ++i) poses.push_back(sampler.next().pose);
    gt.resize(poses.size());
    cloth::run_drape(drape, {}, poses, 0, [&](size_t i, cloth::DrapeResult&& r) { gt[i] = r.positions; });
  }
};

const World& world() {
  static const World w;
  return w;
}

TEST(Infer, GroundTruthImagesGiveTheGroundTruthBack) {
  const World& s = world();
  const size_t nv = s.w.rest_cloth.size() / 3;
  kernels::Kernels methods_kernels = kernels::make_kernels({kernels::Backend::kCpu});
  embed::MethodsRunner runner(s.w.kdsm, s.w.rest_cloth, s.w.triangles, methods_kernels, 3);
  kernels::Kernels kdsm_kernels = kernels::make_kernels({kernels::Backend::kCpu});
  kernels::Kernels body_kernels = kernels::make_kernels({kernels::Backend::kCpu});
  net::ClothDecoder kdsm_path(s.w, 128, "hybrid", kdsm_kernels);
  net::ClothDecoder body_path(s.w, 128, "uvn", body_kernels);
  for (size_t i = 0; i < s.poses.size(); ++i) {
    const embed::PoseMethods m = runner.run(s.poses[i], s.gt[i], i, false);
    // KDSM path. Exact d: the single-parent vertices (Method 1's value) land on the ground
    // truth to float round-off (bound 1e-6 m; measured ≤ 3.7e-7 m over these poses).
    const std::vector<float> exact = kdsm_path.cloth(m.hybrid.d, s.poses[i]);
    double worst_single = 0;
    for (size_t p = 0; p < nv; ++p) {
      if (m.hybrid.state[p] == embed::HybridState::kSingle) worst_single = std::max(worst_single, distance(exact, s.gt[i], p));
    }
    EXPECT_LT(worst_single, 1e-6) << "pose " << i;
    // Through the images: within the round trip's error (measured: mean 0.90–1.01 mm of d,
    // 0.85–0.96 mm in the pose), allowing 1.5× for the skinning's local stretch.
    const cloth::PixelImage img = cloth::encode_pixels(kdsm_path.pixel_map(), s.w.rest_cloth, s.w.triangles, m.hybrid.d);
    const std::vector<float> d_hat = kdsm_path.decode(img.data);
    const std::vector<float> through = kdsm_path.cloth(d_hat, s.poses[i]);
    double trip = 0, err = 0;
    size_t n = 0;
    for (size_t p = 0; p < nv; ++p) {
      if (m.hybrid.state[p] != embed::HybridState::kSingle) continue;
      trip += distance(d_hat, m.hybrid.d, p);
      err += distance(through, s.gt[i], p);
      ++n;
    }
    std::printf("pose %zu: worst single %.3g m, round trip %.3g m, through %.3g m\n", i, worst_single, trip / double(n), err / double(n));
    EXPECT_LT(err / double(n), 1.5 * trip / double(n) + 1e-6) << "pose " << i << ": round trip " << trip / double(n);
    EXPECT_GT(trip / double(n), 0.0);  // the images do round off
    // Baseline path: the offsets frame is orthonormal, so each vertex moves exactly as far as
    // its decoded offset is off.
    const std::vector<float> o_exact = body_path.cloth(m.method2.offsets, s.poses[i]);
    const cloth::PixelImage oimg = cloth::encode_pixels(body_path.pixel_map(), s.w.rest_cloth, s.w.triangles, m.method2.offsets);
    const std::vector<float> o_hat = body_path.decode(oimg.data);
    const std::vector<float> o_through = body_path.cloth(o_hat, s.poses[i]);
    for (size_t p = 0; p < nv; ++p) {
      ASSERT_LT(distance(o_exact, s.gt[i], p), 1e-5) << "pose " << i << " vertex " << p;
      ASSERT_LT(distance(o_through, s.gt[i], p), distance(o_hat, m.method2.offsets, p) + 2e-5) << "vertex " << p;
    }
  }
}

TEST(Volume, CappedCylinderAndCubeHaveTheirVolumes) {
  // An open prism over a regular n-gon (radius 0.3, height 0.5): two boundary loops whose
  // centroid fans close it exactly, volume n/2·r²·sin(2π/n)·h.
  const int n = 24;
  std::vector<float> v;
  std::vector<uint32_t> f;
  for (int ring = 0; ring < 2; ++ring) {
    for (int k = 0; k < n; ++k) {
      const double a = 2 * M_PI * k / n;
      v.insert(v.end(), {float(0.3 * std::cos(a)), float(0.5 * ring), float(0.3 * std::sin(a))});
    }
  }
  for (int k = 0; k < n; ++k) {
    const uint32_t a = uint32_t(k), b = uint32_t((k + 1) % n), c = a + n, d = b + n;
    f.insert(f.end(), {a, c, b, b, c, d});
  }
  const eval::CappedVolume prism(f);
  EXPECT_EQ(prism.num_loops(), 2u);
  EXPECT_NEAR(prism(v), n / 2.0 * 0.09 * std::sin(2 * M_PI / n) * 0.5, 1e-6);
  // Moved and turned, the same.
  std::vector<float> moved = v;
  for (size_t i = 0; i < moved.size(); i += 3) {
    const float x = moved[i], z = moved[i + 2];
    moved[i] = 0.6f * x - 0.8f * z + 1.0f;
    moved[i + 2] = 0.8f * x + 0.6f * z - 2.0f;
  }
  EXPECT_NEAR(prism(moved), prism(v), 1e-6);
  // A unit cube with its top face cut away (one square hole): capped, volume 1.
  const std::vector<float> cube = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
  // Outward faces z = 0, z = 1, y = 0, x = 0, x = 1; the face y = 1 is the hole.
  const std::vector<uint32_t> open = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5,
                                      0, 5, 4, 0, 4, 7, 0, 7, 3, 1, 2, 6, 1, 6, 5};
  ASSERT_EQ(open.size(), 30u);
  const eval::CappedVolume box(open);
  EXPECT_EQ(box.num_loops(), 1u);
  EXPECT_NEAR(box(cube), 1.0, 1e-9);
}

TEST(Volume, ABoundaryThatIsNotLoopsIsAnError) {
  // Two triangles sharing only a vertex: vertex 0 starts two boundary edges.
  const std::vector<uint32_t> bowtie = {0, 1, 2, 0, 3, 4};
  EXPECT_THROW(eval::boundary_loops(bowtie), Error);
}

}  // namespace
}  // namespace kdsm
