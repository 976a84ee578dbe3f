// Inference back to world space (net/infer.h) without a network: the ground truth's own
// d images (and, for the baseline, its UVN offset images) fed through decode → embed → skin
// give the ground truth back, up to the image round trip; and the capped volume
// (eval/volume.h) of shapes whose volume is known.
#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"
#include "cloth/drape.h"
#include "cloth/pixel_image.h"
#include "dataset/pose_sampler.h"
#include "embed/methods.h"
#include "eval/volume.h"
#include "net/infer.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {

double distance(std::span<const float> a, std::span<const float> b, size_t p) {
  return std::hypot(a[3 * p] - b[3 * p], a[3 * p + 1] - b[3 * p + 1], a[3 * p + 2] - b[3 * p + 2]);
}

// The sample's KDSM and shirt.
const net::DatasetWorld& sample_world() {
  static const net::DatasetWorld w = [] {
    net::DatasetWorld out;
    out.kdsm = test::mannequin_kdsm_model();
    const sample::Tshirt shirt = sample::make_tshirt({}, out.kdsm.body);
    out.rest_cloth = shirt.vertices;
    out.triangles = shirt.triangles;
    return out;
  }();
  return w;
}

// And four sampled poses with their drape.
struct World {
  net::DatasetWorld w;
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> gt;
  World() : w(sample_world()) {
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

// Inference reads a predicted image where training's loss did: at the covered pixels only.
// A silhouette vertex's bilinear footprint is partly uncovered; the network's output there
// was never trained (here: 1000, as a network may put anything), and must not reach the
// vertex. With a mask of all ones (the old decoding) it does, by up to hundreds of metres.
TEST(Infer, DecodingReadsOnlyThePixelsTrainingCovered) {
  struct {
    const net::DatasetWorld& w;
  } s{sample_world()};
  const size_t nv = s.w.rest_cloth.size() / 3;
  kernels::Kernels k = kernels::make_kernels({kernels::Backend::kCpu});
  net::ClothDecoder decoder(s.w, 64, "hybrid", k);
  const cloth::PixelMap& map = decoder.pixel_map();
  const uint32_t r = map.resolution;
  ASSERT_EQ(decoder.mask(), cloth::coverage_mask(map, s.w.rest_cloth, s.w.triangles));  // no mask.npy: the rule
  // A smooth field: the rest position itself.
  cloth::PixelImage img = cloth::encode_pixels(map, s.w.rest_cloth, s.w.triangles, s.w.rest_cloth);
  const std::vector<float> clean = cloth::decode_pixels(map, img);
  size_t uncovered = 0;
  for (size_t side = 0; side < 2; ++side) {
    for (size_t pix = 0; pix < size_t(r) * r; ++pix) {
      if (img.mask[side * r * r + pix]) continue;
      ++uncovered;
      for (size_t ch = 0; ch < 3; ++ch) img.data[(side * 3 + ch) * r * r + pix] = 1000.0f;
    }
  }
  ASSERT_GT(uncovered, size_t(r) * r / 4);  // the sides are far from full
  const std::vector<float> read = decoder.decode(img.data);
  cloth::PixelImage all_ones = img;
  all_ones.mask.assign(all_ones.mask.size(), 1);
  const std::vector<float> unmasked = cloth::decode_pixels(map, all_ones);
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < s.w.rest_cloth.size(); ++i) {
    lo[i % 3] = std::min(lo[i % 3], s.w.rest_cloth[i]);
    hi[i % 3] = std::max(hi[i % 3], s.w.rest_cloth[i]);
  }
  size_t silhouette = 0;
  double worst_unmasked = 0;
  for (size_t v = 0; v < nv; ++v) {
    // Its footprint: the 2×2 pixels around its position on its side.
    const size_t side = size_t(map.side[v]);
    const int x0 = int(std::floor(map.pixel[2 * v] - 0.5)), y0 = int(std::floor(map.pixel[2 * v + 1] - 0.5));
    int covered = 0;
    for (int dy = 0; dy < 2; ++dy) {
      for (int dx = 0; dx < 2; ++dx) {
        const int x = std::clamp(x0 + dx, 0, int(r) - 1), y = std::clamp(y0 + dy, 0, int(r) - 1);
        covered += img.mask[side * r * r + size_t(y) * r + size_t(x)];
      }
    }
    for (int a = 0; a < 3; ++a) EXPECT_EQ(read[3 * v + size_t(a)], clean[3 * v + size_t(a)]) << "vertex " << v;
    if (covered == 4) continue;
    ++silhouette;
    EXPECT_GE(covered, 1) << "vertex " << v << " reads no covered pixel";
    // Covered pixels hold interpolations of the field, so the read lies in the field's box
    // (not near its own value: a covered neighbour may show another layer, a sleeve over
    // the torso). One untrained pixel would put it hundreds of metres out.
    for (int a = 0; a < 3; ++a) {
      EXPECT_GE(read[3 * v + size_t(a)], lo[a] - 1e-5f) << "vertex " << v;
      EXPECT_LE(read[3 * v + size_t(a)], hi[a] + 1e-5f) << "vertex " << v;
    }
    worst_unmasked = std::max(worst_unmasked, distance(unmasked, s.w.rest_cloth, v));
  }
  std::printf("%zu of %zu vertices at the silhouette; unmasked, the worst reads %.1f m off\n", silhouette, nv,
              worst_unmasked);
  EXPECT_GT(silhouette, 50u);
  EXPECT_GT(worst_unmasked, 100.0);  // the all-ones decoding is caught by this image

  // The dataset's mask.npy is the one used; one of another resolution is refused, by name.
  net::DatasetWorld w = s.w;
  w.mask = decoder.mask();
  w.mask_resolution = r;
  w.mask_file = "data/mask.npy";
  kernels::Kernels k2 = kernels::make_kernels({kernels::Backend::kCpu});
  EXPECT_EQ(net::ClothDecoder(w, 64, "hybrid", k2).decode(img.data), read);
  w.mask.assign(2 * 32 * 32, 1);
  w.mask_resolution = 32;
  kernels::Kernels k3 = kernels::make_kernels({kernels::Backend::kCpu});
  try {
    net::ClothDecoder bad(w, 64, "hybrid", k3);
    FAIL() << "a 32² mask for 64² images was taken";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("data/mask.npy: a 32² mask for the model's 64² images"), std::string::npos)
        << e.what();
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
  EXPECT_THROW(eval::CappedVolume{bowtie}, Error);
}

}  // namespace
}  // namespace kdsm
