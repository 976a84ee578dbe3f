// Embedding and Method 1 (src/embed/embed.h) on the sample: the shirt embedded in the rest
// KDSM, and the ground-truth drapes of 20 sampled poses mapped back to material space.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "cloth/drape.h"
#include "dataset/pose_sampler.h"
#include "embed/embed.h"
#include "kernels/lbs.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {

struct World {
  sample::Tshirt shirt;
  std::unique_ptr<kernels::PointInTetKernel> kernel;
  std::vector<body::Pose> poses;
  std::vector<std::vector<float>> deformed, gt;  // per pose: KDSM vertices, GT cloth
};

const World& world() {
  static const World w = [] {
    World x;
    const build::Kdsm& k = test::mannequin_kdsm_model();
    x.shirt = sample::make_tshirt({}, k.body);
    x.kernel = kernels::make_point_in_tet_cpu();
    x.kernel->set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()),
                       kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
    dataset::PoseSampler sampler(k.body.skeleton, 77);
    for (int i = 0; i < 20; ++i) x.poses.push_back(sampler.next().pose);
    const cloth::DrapeRig rig(k, x.shirt.vertices, x.shirt.triangles);
    x.gt.resize(x.poses.size());
    cloth::run_drape(rig, {}, x.poses, 0, [&](size_t i, cloth::DrapeResult&& r) { x.gt[i] = r.positions; });
    const kernels::LbsRig lbs{k.tets.vertices, k.joints, k.weights, k.influences,
                              uint32_t(k.body.skeleton.size())};
    for (const body::Pose& pose : x.poses) {
      std::vector<float> transforms;
      body::append_skinning_transforms(k.body.skeleton, pose, transforms);
      x.deformed.emplace_back(k.tets.vertices.size());
      kernels::lbs_cpu(lbs, transforms, {}, x.deformed.back());
    }
    return x;
  }();
  return w;
}

Eigen::Vector3d at(std::span<const float> a, size_t i) {
  return Eigen::Vector3d(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
}

TEST(Embed, RestShirtEmbedsInsideTheRestKdsm) {
  const World& w = world();
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const embed::Embedding e = embed::embed_points(*w.kernel, k.tets.tets, k.tets.vertices, w.shirt.vertices);
  EXPECT_EQ(e.clamped, 0u);
  const std::vector<float> back = embed::apply_embedding(e, k.tets.tets, k.tets.vertices);
  double worst = 0;
  for (size_t v = 0; v < w.shirt.vertices.size() / 3; ++v) {
    worst = std::max(worst, (at(back, v) - at(w.shirt.vertices, v)).norm());
    for (int c = 0; c < 4; ++c) EXPECT_GE(e.bary[4 * v + c], -1e-4f);
  }
  EXPECT_LT(worst, 1e-6);  // metres
}

TEST(Embed, PointsOutsideTheKdsmAreClampedIntoANearbyTetAndCounted) {
  const World& w = world();
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const std::vector<float> points = {0.0f, 1.3f, 0.5f,   // 30 cm in front of the chest
                                     w.shirt.vertices[0], w.shirt.vertices[1], w.shirt.vertices[2]};
  const embed::Embedding e = embed::embed_points(*w.kernel, k.tets.tets, k.tets.vertices, points);
  EXPECT_EQ(e.clamped, 1u);
  float sum = 0;
  for (int c = 0; c < 4; ++c) {
    EXPECT_GE(e.bary[c], 0.0f);
    sum += e.bary[c];
  }
  EXPECT_NEAR(sum, 1.0f, 1e-6f);
  // The clamped point lands on the KDSM's front: no KDSM vertex is much nearer.
  const Eigen::Vector3d inside = at(embed::apply_embedding(e, k.tets.tets, k.tets.vertices), 0);
  double nearest = INFINITY;
  for (size_t v = 0; v < k.tets.num_vertices(); ++v) {
    nearest = std::min(nearest, (at(k.tets.vertices, v) - Eigen::Vector3d(0, 1.3, 0.5)).norm());
  }
  std::printf("clamped point %.1f cm away, nearest KDSM vertex %.1f cm\n",
              1e2 * (inside - Eigen::Vector3d(0, 1.3, 0.5)).norm(), 1e2 * nearest);
  EXPECT_LT((inside - Eigen::Vector3d(0, 1.3, 0.5)).norm(), nearest + 0.01);
}

TEST(Embed, Method1MapsEveryGtVertexWithCandidatesBackExactlyIn20Poses) {
  const World& w = world();
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const auto& tets = k.tets.tets;
  double worst = 0;
  size_t undefined = 0, several = 0, total = 0;
  for (size_t i = 0; i < w.poses.size(); ++i) {
    const embed::Method1Result r = embed::run_method1(*w.kernel, tets, k.tets.vertices, w.deformed[i],
                                                      w.gt[i], w.shirt.vertices, 5, i);
    const size_t np = w.gt[i].size() / 3;
    ASSERT_EQ(r.stats.candidates[0] + r.stats.candidates[1] + r.stats.candidates[2], np);
    ASSERT_EQ(r.stats.parents[0] + r.stats.parents[1] + r.stats.parents[2], np);
    EXPECT_EQ(r.stats.candidates[0], r.stats.parents[0]);  // pruning keeps at least one
    undefined += r.stats.parents[0];
    several += r.stats.parents[2];
    total += np;
    for (size_t p = 0; p < np; ++p) {
      if (r.parent[p] == UINT32_MAX) {
        EXPECT_TRUE(std::isnan(r.d[3 * p]));
        continue;
      }
      // u^m embedded in its rest parent, then skinned: Σ λ' v_k(θ) must be the GT vertex.
      const uint32_t* c = &tets[4 * size_t(r.parent[p])];
      Eigen::Matrix3d e;
      for (int q = 0; q < 3; ++q) e.col(q) = at(k.tets.vertices, c[q + 1]) - at(k.tets.vertices, c[0]);
      const Eigen::Vector3d l = e.fullPivLu().solve(at(r.um, p) - at(k.tets.vertices, c[0]));
      const Eigen::Vector4d lam(1 - l.sum(), l[0], l[1], l[2]);
      Eigen::Vector3d x = Eigen::Vector3d::Zero();
      for (int q = 0; q < 4; ++q) x += lam[q] * at(w.deformed[i], c[q]);
      worst = std::max(worst, (x - at(w.gt[i], p)).norm());
      EXPECT_NEAR(r.d[3 * p], r.um[3 * p] - w.shirt.vertices[3 * p], 1e-6);
    }
    std::printf("pose %2zu: %zu inverted tets; candidates 0/1/many %zu/%zu/%zu, parents %zu/%zu/%zu, "
                "largest list %zu\n", i, r.stats.inverted_tets, r.stats.candidates[0],
                r.stats.candidates[1], r.stats.candidates[2], r.stats.parents[0],
                r.stats.parents[1], r.stats.parents[2], r.stats.largest_list);
  }
  std::printf("Method 1 round trip over 20 poses: max error %.3g cm; %zu of %zu vertices "
              "undefined (no candidate), %zu with several parents\n", 1e2 * worst, undefined, total,
              several);
  EXPECT_LT(worst, 1e-6);  // 1e-4 cm (the paper: 8.9e-6 cm in double)
  // δ must hold the cloth in every pose (DESIGN.md §2). The drape moves cloth up to ~9 cm
  // off the body: δ = 4 cm left 4.5 % of GT vertices outside the deformed KDSM, 6 cm (the
  // default) 0.5 %, 8 cm 0.06 % (with twice the inverted tets).
  EXPECT_LT(double(undefined), 0.01 * double(total));
  EXPECT_GT(several, 0u);  // the drape makes overlapping tets matter
}

TEST(Embed, Method1ChoiceIsSeededAndReproducible) {
  const World& w = world();
  const build::Kdsm& k = test::mannequin_kdsm_model();
  auto run = [&](size_t pose, uint64_t seed) {
    return embed::run_method1(*w.kernel, k.tets.tets, k.tets.vertices, w.deformed[pose], w.gt[pose],
                              w.shirt.vertices, seed, pose);
  };
  // The pose with the most vertices of several parents, where the choice matters.
  size_t pose = 0, most = 0;
  for (size_t i = 0; i < w.poses.size(); ++i) {
    const size_t several = run(i, 1).stats.parents[2];
    if (several > most) {
      most = several;
      pose = i;
    }
  }
  ASSERT_GT(most, 10u);
  const embed::Method1Result a = run(pose, 1), b = run(pose, 1), c = run(pose, 2);
  EXPECT_EQ(a.parent, b.parent);
  size_t differ = 0;
  for (size_t p = 0; p < a.parent.size(); ++p) {
    differ += a.parent[p] != c.parent[p];
    if (a.parents.count(p) == 1) {
      EXPECT_EQ(a.parent[p], c.parent[p]);  // nothing to choose
    }
  }
  EXPECT_GT(differ, 0u);
}

TEST(Embed, GtVertexOutsideTheDeformedKdsmIsUndefinedAndCounted) {
  const World& w = world();
  const build::Kdsm& k = test::mannequin_kdsm_model();
  std::vector<float> gt = w.gt[0];
  gt[0] += 1.0f;  // a metre to the side
  const embed::Method1Result r = embed::run_method1(*w.kernel, k.tets.tets, k.tets.vertices,
                                                    w.deformed[0], gt, w.shirt.vertices, 1, 0);
  EXPECT_EQ(r.parent[0], UINT32_MAX);
  EXPECT_TRUE(std::isnan(r.um[0]) && std::isnan(r.d[0]));
  EXPECT_GE(r.stats.candidates[0], 1u);
}

}  // namespace
}  // namespace kdsm
