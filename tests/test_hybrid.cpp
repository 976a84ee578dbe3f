// The three methods on the sample's ground truth (paper Table 1's shape): Method 1 exact
// but with jumps in d, Method 2 smooth but inexact, the Hybrid nearly exact and smooth.
// Vertex error: u^m embedded in the rest KDSM and skinned through it, against the GT.
// ‖Δd‖: over cloth edges.
#include <gtest/gtest.h>

#include <map>

#include "cloth/drape.h"
#include "cloth/tshirt.h"
#include "dataset/pose_sampler.h"
#include "embed/embed.h"
#include "embed/hybrid.h"
#include "embed/method2.h"
#include "kdsm_fixture.h"
#include "lbs.h"

namespace kdsm {
namespace {

struct Stats {
  double max_err = 0, sum_err = 0, max_dd = 0, sum_dd = 0;
  size_t n_err = 0, n_dd = 0;
  void add_error(double e) { max_err = std::max(max_err, e); sum_err += e; ++n_err; }
  void add_dd(double e) { max_dd = std::max(max_dd, e); sum_dd += e; ++n_dd; }
};

TEST(Hybrid, TableOneShapeOnTenSamplePoses) {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const cloth::Tshirt shirt = cloth::make_tshirt({}, k.body);
  const size_t np = shirt.vertices.size() / 3;
  auto kernel = kernels::make_point_in_tet_cpu();
  kernel->set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()),
                   kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
  const cloth::DrapeRig drape(k, shirt.vertices, shirt.triangles);
  const embed::SurfaceAnchors anchors = embed::make_anchors(k.body.mesh, shirt.vertices);
  dataset::PoseSampler sampler(k.body.skeleton, 6);
  std::vector<body::Pose> poses;
  for (int i = 0; i < 10; ++i) poses.push_back(sampler.next().pose);
  std::vector<std::vector<float>> gt(poses.size());
  cloth::run_drape(drape, {}, poses, 0, [&](size_t i, cloth::DrapeResult&& r) { gt[i] = r.positions; });
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  for (size_t f = 0; f < shirt.triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const auto e = std::minmax(shirt.triangles[f + size_t(c)], shirt.triangles[f + size_t((c + 1) % 3)]);
      edges.emplace_back(e.first, e.second);
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  const kernels::LbsRig lbs{k.tets.vertices, k.joints, k.weights, k.influences,
                            uint32_t(k.body.skeleton.size())};
  Stats m1, m2, hy;
  size_t single = 0, chosen = 0, validated = 0, morphed = 0, m1_undefined = 0;
  int most_rounds = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    std::vector<float> transforms;
    body::append_skinning_transforms(k.body.skeleton, poses[i], transforms);
    std::vector<float> deformed(k.tets.vertices.size());
    kernels::lbs_cpu(lbs, transforms, {}, deformed);
    const embed::Method1Result r1 = embed::run_method1(*kernel, k.tets.tets, k.tets.vertices, deformed,
                                                       gt[i], shirt.vertices, 9, i);
    const embed::Method2Result r2 = embed::run_method2(k.body.mesh, embed::pose_body(k.body, poses[i]),
                                                       anchors, gt[i], shirt.vertices);
    const embed::HybridResult rh = embed::run_hybrid({}, r1.parents, k.tets.tets, k.tets.vertices,
                                                     r2.um, shirt.vertices, shirt.triangles);
    single += rh.single;
    chosen += rh.chosen;
    validated += rh.validated;
    morphed += rh.morphed;
    most_rounds = std::max(most_rounds, rh.rounds);
    // u^m → rest embedding → skinned: the inference path.
    auto errors = [&](const std::vector<float>& um, const std::vector<float>& d, Stats& s, bool skip_nan) {
      std::vector<float> defined = um;
      for (float& x : defined) x = std::isnan(x) ? 0.0f : x;
      const embed::Embedding e = embed::embed_points(*kernel, k.tets.tets, k.tets.vertices, defined);
      const std::vector<float> world = embed::apply_embedding(e, k.tets.tets, deformed);
      for (size_t p = 0; p < np; ++p) {
        if (skip_nan && std::isnan(um[3 * p])) continue;
        s.add_error(std::hypot(world[3 * p] - gt[i][3 * p], world[3 * p + 1] - gt[i][3 * p + 1],
                               world[3 * p + 2] - gt[i][3 * p + 2]));
      }
      for (const auto& [a, b] : edges) {
        if (skip_nan && (std::isnan(d[3 * a]) || std::isnan(d[3 * b]))) continue;
        s.add_dd(std::hypot(d[3 * a] - d[3 * b], d[3 * a + 1] - d[3 * b + 1], d[3 * a + 2] - d[3 * b + 2]));
      }
    };
    errors(r1.um, r1.d, m1, true);
    errors(r2.um, r2.d, m2, false);
    errors(rh.um, rh.d, hy, false);
    m1_undefined += r1.stats.parents[0];
  }
  auto row = [](const char* name, const Stats& s) {
    std::printf("| %-8s | %10.4g | %10.4g | %10.4g | %10.4g |\n", name, 1e2 * s.max_err,
                1e2 * s.sum_err / double(s.n_err), 1e2 * s.max_dd, 1e2 * s.sum_dd / double(s.n_dd));
  };
  std::printf("| method   | max err cm | mean err cm | max Δd cm | mean Δd cm |\n");
  row("Method 1", m1);
  row("Method 2", m2);
  row("Hybrid", hy);
  const double total = double(single + chosen + validated + morphed);
  std::printf("hybrid: %.2f%% single parent, %.2f%% chosen, %.2f%% validated, %.2f%% morphed; "
              "at most %d rounds; Method 1 undefined on %zu vertices\n", 100 * single / total,
              100 * chosen / total, 100 * validated / total, 100 * morphed / total, most_rounds,
              m1_undefined);
  const double mean1 = m1.sum_err / double(m1.n_err), mean2 = m2.sum_err / double(m2.n_err),
               meanh = hy.sum_err / double(hy.n_err);
  EXPECT_LT(mean1, 1e-5);          // Method 1 is exact where defined
  EXPECT_LT(meanh, 0.2 * mean2);   // the hybrid's mean error far below Method 2's
  EXPECT_LT(hy.max_dd, 0.5 * m1.max_dd);  // and its worst jump far below Method 1's
  EXPECT_LT(most_rounds, embed::HybridConfig{}.max_rounds);  // the loop ended by itself
}

}  // namespace
}  // namespace kdsm
