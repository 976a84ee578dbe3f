// Point-in-tet candidates and pruning (kernels/point_in_tet.h) against a brute-force oracle:
// every point against every tet in double, on small Kuhn-split grids deformed until tets
// overlap and invert, with points on faces, edges and vertices and just outside the mesh.
// PointInTetConformance.*: the Vulkan backend against the CPU oracle on the same inputs
// (seeded grids of several sizes, and the sample KDSM in sampled poses).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <bit>
#include <chrono>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>
#include <set>
#include <tuple>

#include "base/error.h"
#include "body/skeleton.h"
#include "cloth/drape.h"
#include "dataset/pose_sampler.h"
#include "embed/methods.h"
#include "kernels/kernels.h"
#include "kernels/lbs.h"
#include "kernels/point_in_tet.h"
#include "kernels/point_in_tet_vk.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"
#include "tests/vk_test_env.h"

namespace kdsm {
namespace {

struct Mesh {
  std::vector<float> vertices;
  std::vector<uint32_t> tets;
};

// n³ cubes of side h, each split into six tets around its main diagonal (a conforming mesh).
Mesh kuhn_grid(int n, float h) {
  Mesh m;
  auto id = [&](int x, int y, int z) { return uint32_t((z * (n + 1) + y) * (n + 1) + x); };
  for (int z = 0; z <= n; ++z)
    for (int y = 0; y <= n; ++y)
      for (int x = 0; x <= n; ++x) m.vertices.insert(m.vertices.end(), {x * h, y * h, z * h});
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        for (const auto& p : perms) {
          int c[3] = {x, y, z};
          uint32_t t[4];
          t[0] = id(c[0], c[1], c[2]);
          for (int k = 0; k < 3; ++k) {
            ++c[p[k]];
            t[k + 1] = id(c[0], c[1], c[2]);
          }
          m.tets.insert(m.tets.end(), t, t + 4);
        }
  return m;
}

Eigen::Vector3d vert(const Mesh& m, uint32_t i) {
  return Eigen::Vector3d(m.vertices[3 * i], m.vertices[3 * i + 1], m.vertices[3 * i + 2]);
}

// Barycentrics of p in tet t, in double.
Eigen::Vector4d bary_double(const Mesh& m, uint32_t t, const Eigen::Vector3d& p) {
  const uint32_t* c = &m.tets[4 * t];
  Eigen::Matrix3d e;
  e << vert(m, c[1]) - vert(m, c[0]), vert(m, c[2]) - vert(m, c[0]), vert(m, c[3]) - vert(m, c[0]);
  const Eigen::Vector3d l = e.fullPivLu().solve(p - vert(m, c[0]));
  return {1 - l.sum(), l[0], l[1], l[2]};
}

struct Case {
  Mesh mesh;
  std::vector<float> points;
};

// A deformed grid (vertices jittered by `jitter` cells) and points: random inside the box
// and beyond it, and exactly on vertices, edge midpoints and face centroids of tets.
Case make_case(uint32_t seed, int n, float jitter) {
  std::mt19937 rng(seed);
  Case c;
  c.mesh = kuhn_grid(n, 0.02f);
  std::uniform_real_distribution<float> u(-1, 1);
  for (float& x : c.mesh.vertices) x += jitter * 0.02f * u(rng);
  std::uniform_real_distribution<float> box(-0.01f, 0.02f * float(n) + 0.01f);
  for (int i = 0; i < 300; ++i) c.points.insert(c.points.end(), {box(rng), box(rng), box(rng)});
  std::uniform_int_distribution<size_t> tet(0, c.mesh.tets.size() / 4 - 1);
  for (int i = 0; i < 60; ++i) {
    const uint32_t* t = &c.mesh.tets[4 * tet(rng)];
    Eigen::Vector3d p = vert(c.mesh, t[0]);                                    // a vertex
    if (i % 3 == 1) p = 0.5 * (vert(c.mesh, t[0]) + vert(c.mesh, t[1]));       // an edge
    if (i % 3 == 2) p = (vert(c.mesh, t[0]) + vert(c.mesh, t[1]) + vert(c.mesh, t[2])) / 3;  // a face
    c.points.insert(c.points.end(), {float(p.x()), float(p.y()), float(p.z())});
  }
  return c;
}

void expect_matches_brute_force(const Case& c, const kernels::PointInTetParams& params,
                                const kernels::TetCandidates& got, size_t* borderline) {
  const size_t np = c.points.size() / 3, nt = c.mesh.tets.size() / 4;
  ASSERT_EQ(got.num_points(), np);
  for (size_t p = 0; p < np; ++p) {
    const Eigen::Vector3d q(c.points[3 * p], c.points[3 * p + 1], c.points[3 * p + 2]);
    std::set<uint32_t> want, maybe;
    for (uint32_t t = 0; t < nt; ++t) {
      const double lo = bary_double(c.mesh, t, q).minCoeff();
      if (std::abs(lo + params.epsilon) < 1e-5) {
        maybe.insert(t);  // within float round-off of the tolerance: either answer is right
      } else if (lo >= -params.epsilon) {
        want.insert(t);
      }
    }
    std::set<uint32_t> have;
    for (uint32_t e = got.offsets[p]; e < got.offsets[p + 1]; ++e) {
      const uint32_t t = got.tets[e];
      EXPECT_TRUE(have.insert(t).second) << "point " << p << ": tet " << t << " twice";
      if (e > got.offsets[p]) {
        EXPECT_LT(got.tets[e - 1], t) << "not ascending";
      }
      const Eigen::Vector4d l = bary_double(c.mesh, t, q);
      for (int k = 0; k < 4; ++k) EXPECT_NEAR(got.bary[4 * e + k], l[k], 1e-5) << "point " << p;
    }
    for (uint32_t t : maybe) {
      have.erase(t);
      ++*borderline;
    }
    EXPECT_EQ(have, want) << "point " << p;
  }
}

TEST(PointInTet, BvhHoldsEveryTetOnceAndBoxesContainThem) {
  const Case c = make_case(1, 5, 0.3f);
  const kernels::TetBvh bvh = kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets, 4);
  std::vector<int> seen(c.mesh.tets.size() / 4, 0);
  for (uint32_t t : bvh.leaf_tets) ++seen[t];
  for (int s : seen) EXPECT_EQ(s, 1);
  const std::vector<float> box = kernels::refit_tet_bvh(bvh, c.mesh.tets, c.mesh.vertices, 0.001f);
  size_t leaves = 0;
  for (size_t n = 0; n < bvh.num_nodes(); ++n) {
    const float* b = &box[6 * n];
    if (bvh.count[n] == 0) {
      for (uint32_t k : {bvh.first[n], bvh.first[n] + 1}) {
        ASSERT_GT(k, n);  // children come later (breadth-first)
        for (int a = 0; a < 3; ++a) {
          EXPECT_LE(b[a], box[6 * k + a]);
          EXPECT_GE(b[3 + a], box[6 * k + 3 + a]);
        }
      }
      continue;
    }
    ++leaves;
    EXPECT_LE(bvh.count[n], 4u);
    for (uint32_t i = bvh.first[n]; i < bvh.first[n] + bvh.count[n]; ++i) {
      for (int k = 0; k < 4; ++k) {
        const float* v = &c.mesh.vertices[3 * c.mesh.tets[4 * bvh.leaf_tets[i] + k]];
        for (int a = 0; a < 3; ++a) {
          EXPECT_LE(b[a], v[a] - 0.001f + 1e-7f);
          EXPECT_GE(b[3 + a], v[a] + 0.001f - 1e-7f);
        }
      }
    }
  }
  EXPECT_GE(leaves, c.mesh.tets.size() / 4 / 4);
}

TEST(PointInTet, CpuCandidatesEqualBruteForceOnDeformedGrids) {
  size_t borderline = 0, pairs = 0;
  for (uint32_t seed : {1u, 2u, 3u}) {
    for (float jitter : {0.0f, 0.2f, 0.6f}) {  // 0.6 cells: tets overlap and invert
      const Case c = make_case(seed, 5, jitter);
      auto k = kernels::make_point_in_tet_cpu();
      k->set_mesh(c.mesh.tets, uint32_t(c.mesh.vertices.size() / 3),
                  kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets));
      for (auto strategy : {kernels::QueryStrategy::kTraverse, kernels::QueryStrategy::kSweep}) {
        SCOPED_TRACE(strategy == kernels::QueryStrategy::kSweep ? "sweep" : "traverse");
        kernels::TetCandidates got;
        kernels::PointInTetParams params;
        params.strategy = strategy;
        k->run(c.mesh.vertices, c.points, params, &got, nullptr);
        expect_matches_brute_force(c, params, got, &borderline);
        pairs += got.tets.size();
      }
    }
  }
  EXPECT_GT(pairs, 2000u);
  EXPECT_LT(borderline, pairs / 1000 + 1) << "too many pairs on the tolerance's edge";
}

TEST(PointInTet, PointsOutsideHaveNoCandidates) {
  const Case c = make_case(4, 3, 0.0f);
  auto k = kernels::make_point_in_tet_cpu();
  k->set_mesh(c.mesh.tets, uint32_t(c.mesh.vertices.size() / 3),
              kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets));
  const std::vector<float> out = {-0.01f, 0.03f, 0.03f, 0.03f, 0.07f, 0.03f, 1.0f, 1.0f, 1.0f};
  kernels::TetCandidates cand, parents;
  k->run(c.mesh.vertices, out, {}, &cand, &parents);
  for (size_t p = 0; p < 3; ++p) {
    EXPECT_EQ(cand.count(p), 0u);
    EXPECT_EQ(parents.count(p), 0u);
  }
}

// Two tets sharing the face (1, 2, 3); a second pair far apart in the mesh's numbering
// (its own four vertices) laid over the first.
Mesh hand_built() {
  Mesh m;
  m.vertices = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1,  // 0..4
                0.1f, 0.1f, 0.1f, 0.9f, 0.1f, 0.1f, 0.1f, 0.9f, 0.1f, 0.1f, 0.1f, 0.9f};  // 5..8
  m.tets = {0, 1, 2, 3, 4, 2, 1, 3, 5, 6, 7, 8};
  return m;
}

// Integer corners make every determinant exact in int64, an oracle independent of the
// kernel's doubles: a tet is inverted when it is ≤ 0 (flat ones, which small coordinates make
// common, included), or when a corner is NaN. 1 003 tets leave three past the last group of
// four; vertex 199, the last, is used, so its groups take the one-at-a-time path.
TEST(PointInTet, InvertedTetsAreCountedExactly) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> coordinate(-3, 3);
  std::uniform_int_distribution<uint32_t> vertex(0, 199);
  std::vector<int64_t> at(600);
  for (int64_t& c : at) c = coordinate(rng);
  std::vector<uint32_t> tets(4 * 1003);
  for (uint32_t& v : tets) v = vertex(rng);
  auto expected = [&](const std::vector<bool>& nan) {
    size_t n = 0;
    for (size_t t = 0; t < tets.size() / 4; ++t) {
      const uint32_t* q = &tets[4 * t];
      int64_t e[3][3];
      for (int k = 0; k < 3; ++k) {
        for (int a = 0; a < 3; ++a) e[k][a] = at[3 * q[k + 1] + size_t(a)] - at[3 * q[0] + size_t(a)];
      }
      const int64_t det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                          e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                          e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
      n += det <= 0 || nan[q[0]] || nan[q[1]] || nan[q[2]] || nan[q[3]];
    }
    return n;
  };
  std::vector<float> vertices(at.begin(), at.end());
  std::vector<bool> nan(200, false);
  const size_t clean = expected(nan);
  EXPECT_GT(clean, 300u);  // flat and inverted ones both common
  EXPECT_LT(clean, 900u);
  EXPECT_EQ(kernels::count_inverted_tets(tets, vertices), clean);
  EXPECT_EQ(kernels::count_inverted_tets(std::span(tets).first(4 * 5), vertices),
            kernels::count_inverted_tets(std::span(tets).first(4 * 4), vertices) +
                kernels::count_inverted_tets(std::span(tets).subspan(4 * 4, 4), vertices));
  for (uint32_t v : {7u, 199u}) {
    vertices[3 * v + 1] = std::numeric_limits<float>::quiet_NaN();
    nan[v] = true;
  }
  EXPECT_GT(expected(nan), clean);
  EXPECT_EQ(kernels::count_inverted_tets(tets, vertices), expected(nan));
  // A unit corner tet, positive, then mirrored.
  const std::vector<float> unit = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  EXPECT_EQ(kernels::count_inverted_tets(std::vector<uint32_t>{0, 1, 2, 3}, unit), 0u);
  EXPECT_EQ(kernels::count_inverted_tets(std::vector<uint32_t>{1, 0, 2, 3}, unit), 1u);
}

TEST(PointInTet, PruningKeepsOneOfTwoTetsSharingTheFaceThePointIsOn) {
  const Mesh m = hand_built();
  auto k = kernels::make_point_in_tet_cpu();
  k->set_mesh(m.tets, 9, kernels::build_tet_bvh(m.vertices, m.tets, 1));
  const std::vector<float> on_face = {0.5f, 0.45f, 0.05f};  // on x + y + z = 1, outside tet 2
  kernels::TetCandidates cand, parents;
  k->run(m.vertices, on_face, {}, &cand, &parents);
  ASSERT_EQ(cand.count(0), 2u);
  EXPECT_EQ(parents.count(0), 1u);
}

TEST(PointInTet, PruningKeepsTwoParentsOfOverlappingTetsFromDifferentParts) {
  const Mesh m = hand_built();
  auto k = kernels::make_point_in_tet_cpu();
  k->set_mesh(m.tets, 9, kernels::build_tet_bvh(m.vertices, m.tets, 1));
  const std::vector<float> inside_both = {0.2f, 0.2f, 0.2f};  // in tets 0 and 2, not 1
  kernels::TetCandidates cand, parents;
  k->run(m.vertices, inside_both, {}, &cand, &parents);
  ASSERT_EQ(cand.count(0), 2u);
  ASSERT_EQ(parents.count(0), 2u);
  // Deepest first: tet 2's minimum barycentric (its own corner region) against tet 0's 0.2.
  std::set<uint32_t> got(parents.tets.begin(), parents.tets.end());
  EXPECT_EQ(got, (std::set<uint32_t>{0, 2}));
}

TEST(PointInTet, BadShapesAreRejected) {
  const Mesh m = hand_built();
  auto k = kernels::make_point_in_tet_cpu();
  EXPECT_THROW(k->set_mesh(m.tets, 8, kernels::build_tet_bvh(m.vertices, m.tets)), Error);
  k->set_mesh(m.tets, 9, kernels::build_tet_bvh(m.vertices, m.tets));
  const std::vector<float> short_vertices(3 * 8);
  EXPECT_THROW(k->run(short_vertices, std::vector<float>{0, 0, 0}, {}, nullptr, nullptr), Error);
}

// ---- Conformance: the Vulkan backend against the CPU oracle --------------------------

// Outputs holding stale garbage, so a field the run forgets to overwrite shows.
kernels::TetCandidates poisoned() {
  kernels::TetCandidates c;
  c.offsets.assign(5, 0xdeadbeefu);
  c.tets.assign(7, 0xdeadbeefu);
  c.bary.assign(28, std::numeric_limits<float>::quiet_NaN());
  return c;
}

struct Result {
  kernels::TetCandidates candidates = poisoned(), parents = poisoned();
  double ms = 0;  // last_device_ms
};

Result run_kernel(kernels::PointInTetKernel& k, std::span<const float> vertices,
                  std::span<const float> points, const kernels::PointInTetParams& params) {
  Result r;
  k.run(vertices, points, params, &r.candidates, &r.parents);
  r.ms = k.last_device_ms();
  return r;
}

// Where the backends may legitimately disagree (DESIGN.md §5): a pair listed by one side
// only whose minimum barycentric is within kBorder of −ε. Vulkan allows a float division
// 2.5 ulp, ≤ 3e-7 for |λ| ≤ 1; every other operation rounds as on the CPU (`precise`).
constexpr float kBorder = 1e-6f;

struct Agreement {
  size_t pairs = 0;               // candidates listed by the CPU
  size_t borderline = 0;          // pairs on one side only, within kBorder of the tolerance
  size_t bary_not_bit_equal = 0;  // common pairs whose barycentrics differ in any bit
  double max_bary_diff = 0;
  size_t parents_set_aside = 0;  // points whose candidates differ, so pruning may too
};

// n = 0 may come with null pointers (empty vectors), which memcmp must not be given.
bool same_bits(const float* a, const float* b, size_t n) { return n == 0 || std::memcmp(a, b, 4 * n) == 0; }

// Candidates and parents of both backends for the same input, point by point.
Agreement compare_backends(const Result& cpu, const Result& gpu, float epsilon) {
  Agreement a;
  const kernels::TetCandidates &c = cpu.candidates, &g = gpu.candidates;
  EXPECT_EQ(g.num_points(), c.num_points());
  EXPECT_EQ(gpu.parents.num_points(), c.num_points());
  if (g.num_points() != c.num_points() || gpu.parents.num_points() != c.num_points()) return a;
  EXPECT_EQ(g.tets.size() * 4, g.bary.size());
  EXPECT_EQ(g.offsets.back(), g.tets.size());
  a.pairs = c.tets.size();
  for (size_t p = 0; p < c.num_points(); ++p) {
    bool identical = true;
    uint32_t i = c.offsets[p], j = g.offsets[p];
    const uint32_t i1 = c.offsets[p + 1], j1 = g.offsets[p + 1];
    for (uint32_t e = j + 1; e < j1; ++e) EXPECT_LT(g.tets[e - 1], g.tets[e]) << "point " << p;
    auto one_side = [&](const kernels::TetCandidates& side, uint32_t e, const char* who) {
      identical = false;
      const float* l = &side.bary[4 * size_t(e)];
      const float lo = std::min(std::min(l[0], l[1]), std::min(l[2], l[3]));
      if (std::abs(lo + epsilon) <= kBorder) {
        ++a.borderline;
      } else {
        ADD_FAILURE() << "point " << p << ": tet " << side.tets[e] << " only on the " << who
                      << " (min barycentric " << lo << ")";
      }
    };
    while (i < i1 || j < j1) {
      if (j == j1 || (i < i1 && c.tets[i] < g.tets[j])) {
        one_side(c, i++, "cpu");
      } else if (i == i1 || g.tets[j] < c.tets[i]) {
        one_side(g, j++, "gpu");
      } else {
        const float* lc = &c.bary[4 * size_t(i)];
        const float* lg = &g.bary[4 * size_t(j)];
        if (!same_bits(lc, lg, 4)) {
          identical = false;
          ++a.bary_not_bit_equal;
        }
        for (int k = 0; k < 4; ++k) {
          a.max_bary_diff = std::max(a.max_bary_diff, double(std::abs(lc[k] - lg[k])));
        }
        ++i;
        ++j;
      }
    }
    if (!identical) {
      ++a.parents_set_aside;
      continue;
    }
    // Same candidates bit for bit: pruning, a deterministic rule, must agree exactly.
    const kernels::TetCandidates &cp = cpu.parents, &gp = gpu.parents;
    const uint32_t n = cp.offsets[p + 1] - cp.offsets[p];
    EXPECT_EQ(gp.offsets[p + 1] - gp.offsets[p], n) << "parents of point " << p;
    if (gp.offsets[p + 1] - gp.offsets[p] != n) continue;
    for (uint32_t k = 0; k < n; ++k) {
      const uint32_t ec = cp.offsets[p] + k, eg = gp.offsets[p] + k;
      EXPECT_EQ(gp.tets[eg], cp.tets[ec]) << "parent " << k << " of point " << p;
      EXPECT_TRUE(same_bits(&gp.bary[4 * size_t(eg)], &cp.bary[4 * size_t(ec)], 4))
          << "parent " << k << " of point " << p;
    }
  }
  return a;
}

// Every disagreement explained by the tolerance's edge, and rare; barycentrics within 1e-6
// (a few ulps of values ≤ 1; on lavapipe they are bit-equal).
void expect_agreement(const Agreement& a, const std::string& what) {
  EXPECT_LE(a.borderline, a.pairs / 1000) << what << ": too many pairs on the tolerance's edge";
  EXPECT_LE(a.max_bary_diff, 1e-6) << what;
}

class PointInTetConformance : public ::testing::Test {
 protected:
  void SetUp() override { KDSM_REQUIRE_VULKAN(); }
  void TearDown() override { test::expect_no_validation_messages(); }
};

// Extra points: random in the grid's box and beyond it (most inside some tet).
std::vector<float> more_points(const Case& c, int n, size_t count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> box(-0.01f, 0.02f * float(n) + 0.01f);
  std::vector<float> p = c.points;
  while (p.size() < 3 * count) p.push_back(box(rng));
  p.resize(3 * count);
  return p;
}

// The CPU backend's two strategies on the same input: the same candidates and parents,
// bit for bit (they test the same leaves' boxes with the same operations).
void expect_strategies_agree(kernels::PointInTetKernel& k, std::span<const float> vertices,
                             std::span<const float> points, kernels::PointInTetParams params,
                             const std::string& what, size_t* pairs) {
  params.strategy = kernels::QueryStrategy::kTraverse;
  const Result walk = run_kernel(k, vertices, points, params);
  params.strategy = kernels::QueryStrategy::kSweep;
  const Result sweep = run_kernel(k, vertices, points, params);
  EXPECT_EQ(sweep.candidates.offsets, walk.candidates.offsets) << what;
  EXPECT_EQ(sweep.candidates.tets, walk.candidates.tets) << what;
  ASSERT_EQ(sweep.candidates.bary.size(), walk.candidates.bary.size()) << what;
  EXPECT_TRUE(same_bits(sweep.candidates.bary.data(), walk.candidates.bary.data(), walk.candidates.bary.size()))
      << what;
  EXPECT_EQ(sweep.parents.offsets, walk.parents.offsets) << what;
  EXPECT_EQ(sweep.parents.tets, walk.parents.tets) << what;
  *pairs += walk.candidates.tets.size();
}

TEST(PointInTet, SweepAndTraversalAgreeBitForBitOnGrids) {
  struct Grid {
    uint32_t seed;
    int n;
    float jitter;
    uint32_t leaf_size;  // 17: past the sweep's limit, so both traverse
    size_t points;
  };
  const Grid grids[] = {{31, 1, 0.0f, 4, 1},  {32, 3, 0.6f, 1, 65},  {33, 4, 0.3f, 2, 700}, {34, 5, 0.6f, 7, 2000},
                        {35, 6, 0.4f, 16, 3000}, {36, 4, 0.2f, 17, 500}, {37, 8, 0.5f, 4, 6000}};
  const kernels::PointInTetParams params_list[] = {{1e-3f, 1e-4f}, {0.0f, 0.0f}, {0.01f, 0.05f}};
  auto k = kernels::make_point_in_tet_cpu();
  size_t pairs = 0;
  for (const Grid& grid : grids) {
    const Case c = make_case(grid.seed, grid.n, grid.jitter);
    std::vector<float> points = more_points(c, grid.n, grid.points, grid.seed + 200);
    // Points no box holds or that stretch the sweep's grid: non-finite, far away, repeated.
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    points.insert(points.end(), {nan, 0.01f, 0.01f, inf, 0.0f, 0.0f, -inf, -inf, -inf, 1e30f, 1e30f, -1e30f});
    points.insert(points.end(), points.begin(), points.begin() + 30);
    k->set_mesh(c.mesh.tets, uint32_t(c.mesh.vertices.size() / 3),
                kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets, grid.leaf_size));
    for (const kernels::PointInTetParams& params : params_list) {
      expect_strategies_agree(*k, c.mesh.vertices, points, params,
                              "grid seed " + std::to_string(grid.seed) + " epsilon " + std::to_string(params.epsilon),
                              &pairs);
    }
    for (float cell : {0.05f, 0.5f, 4.0f, 50.0f}) {
      kernels::PointInTetParams params;
      params.sweep_cell = cell;
      expect_strategies_agree(*k, c.mesh.vertices, points, params, "cell scale " + std::to_string(cell), &pairs);
    }
    expect_strategies_agree(*k, c.mesh.vertices, {}, {}, "no points", &pairs);
  }
  EXPECT_GT(pairs, 50000u);
  kernels::PointInTetParams bad;
  bad.sweep_cell = 0;
  EXPECT_THROW(k->run(make_case(31, 1, 0).mesh.vertices, std::vector<float>{0, 0, 0}, bad, nullptr, nullptr), Error);
}

// The sample KDSM in sampled poses: points near tet centroids, on vertices, and anywhere
// in the deformed mesh's box.
TEST(PointInTet, SweepAndTraversalAgreeBitForBitOnTheSampleKdsm) {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const kernels::LbsRig rig{k.tets.vertices, k.joints, k.weights, k.influences,
                            uint32_t(k.body.skeleton.size())};
  const auto nv = uint32_t(k.tets.num_vertices());
  auto cpu = kernels::make_point_in_tet_cpu();
  cpu->set_mesh(k.tets.tets, nv, kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
  dataset::PoseSampler sampler(k.body.skeleton, 707);
  std::mt19937 rng(708);
  size_t pairs = 0;
  for (int pose = 0; pose < 3; ++pose) {
    std::vector<float> transforms;
    body::append_skinning_transforms(k.body.skeleton, sampler.next().pose, transforms);
    std::vector<float> v(k.tets.vertices.size());
    kernels::lbs_cpu(rig, transforms, {}, v);
    std::uniform_int_distribution<size_t> tet(0, k.tets.num_tets() - 1), vertex(0, nv - 1);
    std::uniform_real_distribution<float> jitter(-0.01f, 0.01f), any(-1.0f, 1.0f);
    std::vector<float> points;
    for (int i = 0; i < 8000; ++i) {
      Eigen::Vector3f p = Eigen::Vector3f::Zero();
      if (i < 6000) {
        const uint32_t* t = &k.tets.tets[4 * tet(rng)];
        for (int c = 0; c < 4; ++c) p += Eigen::Vector3f(&v[3 * t[c]]) / 4;
        p += Eigen::Vector3f(jitter(rng), jitter(rng), jitter(rng));
      } else if (i < 7000) {
        p = Eigen::Vector3f(&v[3 * vertex(rng)]);
      } else {
        p = Eigen::Vector3f(any(rng), any(rng), any(rng)) + Eigen::Vector3f(0, 1, 0);
      }
      points.insert(points.end(), {p.x(), p.y(), p.z()});
    }
    expect_strategies_agree(*cpu, v, points, {}, "pose " + std::to_string(pose), &pairs);
  }
  EXPECT_GT(pairs, 20000u);
}

TEST_F(PointInTetConformance, GridsOfSeveralSizesMatchTheCpuOracle) {
  struct Grid {
    uint32_t seed;
    int n;
    float jitter;
    uint32_t leaf_size;
    size_t points;  // not multiples of the workgroup size (64 or 128), except one
  };
  const Grid grids[] = {{21, 1, 0.0f, 4, 1},     {22, 2, 0.3f, 1, 63},  {23, 3, 0.6f, 4, 65},
                        {24, 5, 0.2f, 7, 360},   {25, 5, 0.6f, 4, 257}, {26, 8, 0.4f, 4, 4096},
                        {27, 12, 0.3f, 2, 9001}, {28, 4, 0.0f, 4, 1000}};
  const kernels::PointInTetParams params_list[] = {{1e-3f, 1e-4f}, {0.0f, 0.0f}, {0.01f, 0.05f}};
  // One kernel for every case: its device arrays hold the previous case's data (poison).
  auto gpu = kernels::make_point_in_tet_vk();
  auto cpu = kernels::make_point_in_tet_cpu();
  size_t pairs = 0, not_bit_equal = 0, borderline = 0;
  double max_diff = 0;
  for (const Grid& grid : grids) {
    const Case c = make_case(grid.seed, grid.n, grid.jitter);
    const std::vector<float> points = more_points(c, grid.n, grid.points, grid.seed + 100);
    const kernels::TetBvh bvh =
        kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets, grid.leaf_size);
    const auto nv = uint32_t(c.mesh.vertices.size() / 3);
    cpu->set_mesh(c.mesh.tets, nv, bvh);
    gpu->set_mesh(c.mesh.tets, nv, bvh);
    for (const kernels::PointInTetParams& params : params_list) {
      const std::string what = "grid " + std::to_string(grid.n) + " seed " +
                               std::to_string(grid.seed) + " epsilon " +
                               std::to_string(params.epsilon);
      const Result want = run_kernel(*cpu, c.mesh.vertices, points, params);
      const Result got = run_kernel(*gpu, c.mesh.vertices, points, params);
      const Agreement a = compare_backends(want, got, params.epsilon);
      expect_agreement(a, what);
      if (a.borderline == 0) {
        EXPECT_EQ(got.candidates.offsets, want.candidates.offsets) << what;
      }
      pairs += a.pairs;
      not_bit_equal += a.bary_not_bit_equal;
      borderline += a.borderline;
      max_diff = std::max(max_diff, a.max_bary_diff);
    }
  }
  EXPECT_GT(pairs, 20000u);
  std::cout << "[ report   ] " << pairs << " candidate pairs, " << borderline << " borderline, "
            << not_bit_equal << " not bit-equal, max |Δλ| " << max_diff << "\n";
  RecordProperty("pairs", std::to_string(pairs));
  RecordProperty("not_bit_equal", std::to_string(not_bit_equal));
}

TEST_F(PointInTetConformance, RefitBoxesAreTheCpuRefitBitForBit) {
  auto gpu = kernels::make_point_in_tet_vk();
  for (const auto& [seed, n, leaf_size] :
       {std::tuple{31u, 1, 4u}, {32u, 4, 1u}, {33u, 9, 4u}, {34u, 6, 5u}}) {
    const Case c = make_case(seed, n, 0.5f);
    const kernels::TetBvh bvh = kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets, leaf_size);
    gpu->set_mesh(c.mesh.tets, uint32_t(c.mesh.vertices.size() / 3), bvh);
    for (float margin : {0.0f, 1e-3f, 0.0137f}) {
      const std::vector<float> want =
          kernels::refit_tet_bvh(bvh, c.mesh.tets, c.mesh.vertices, margin);
      const std::vector<float> got = kernels::point_in_tet_vk_refit(*gpu, c.mesh.vertices, margin);
      ASSERT_EQ(got.size(), want.size());
      for (size_t i = 0; i < want.size(); ++i) {
        ASSERT_EQ(std::bit_cast<uint32_t>(got[i]), std::bit_cast<uint32_t>(want[i]))
            << "node " << i / 6 << " coordinate " << i % 6 << " margin " << margin << ": " << got[i]
            << " vs " << want[i];
      }
    }
  }
}

TEST_F(PointInTetConformance, CandidatesThatDoNotFitGrowInASecondSubmit) {
  kernels::PointInTetVkOptions options;
  options.initial_capacity = 1;
  auto gpu = kernels::make_point_in_tet_vk(options);
  auto cpu = kernels::make_point_in_tet_cpu();
  const Case c = make_case(41, 4, 0.4f);
  const kernels::TetBvh bvh = kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets);
  const auto nv = uint32_t(c.mesh.vertices.size() / 3);
  cpu->set_mesh(c.mesh.tets, nv, bvh);
  gpu->set_mesh(c.mesh.tets, nv, bvh);
  const kernels::PointInTetParams params;
  const Result want = run_kernel(*cpu, c.mesh.vertices, c.points, params);
  for (int run = 0; run < 2; ++run) {  // each run makes room for 1 entry again: each overflows
    const Result got = run_kernel(*gpu, c.mesh.vertices, c.points, params);
    EXPECT_EQ(kernels::point_in_tet_vk_stats(*gpu).submits, 3u);  // the lists' read-back is the third
    expect_agreement(compare_backends(want, got, params.epsilon), "grown");
    EXPECT_EQ(got.candidates.offsets, want.candidates.offsets);
  }
  // Only the parents asked for, then only the candidates.
  kernels::TetCandidates parents = poisoned(), candidates = poisoned();
  gpu->run(c.mesh.vertices, c.points, params, nullptr, &parents);
  EXPECT_EQ(parents.tets, want.parents.tets);
  gpu->run(c.mesh.vertices, c.points, params, &candidates, nullptr);
  EXPECT_EQ(candidates.tets, want.candidates.tets);
}

TEST_F(PointInTetConformance, NoPointsAndOutsidePointsGiveEmptyLists) {
  auto gpu = kernels::make_point_in_tet_vk();
  const Case c = make_case(42, 3, 0.0f);
  gpu->set_mesh(c.mesh.tets, uint32_t(c.mesh.vertices.size() / 3),
                kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets));
  Result none = run_kernel(*gpu, c.mesh.vertices, {}, {});
  EXPECT_EQ(none.candidates.offsets, std::vector<uint32_t>{0});
  EXPECT_TRUE(none.candidates.tets.empty());
  EXPECT_EQ(none.parents.offsets, std::vector<uint32_t>{0});
  const std::vector<float> outside = {-0.01f, 0.03f, 0.03f, 1.0f, 1.0f, 1.0f};
  Result out = run_kernel(*gpu, c.mesh.vertices, outside, {});
  EXPECT_EQ(out.candidates.offsets, (std::vector<uint32_t>{0, 0, 0}));
  EXPECT_EQ(out.parents.offsets, (std::vector<uint32_t>{0, 0, 0}));
}

// A batch's poses against the CPU oracle one by one: results[b] as run() would give.
void expect_batch_matches(kernels::PointInTetKernel& cpu, std::span<const float> vertices, size_t pose_floats,
                          const std::vector<std::vector<float>>& points,
                          const std::vector<kernels::PointInTetResult>& got, const kernels::PointInTetParams& params,
                          const std::string& what) {
  ASSERT_EQ(got.size(), points.size());
  const bool shared = vertices.size() == pose_floats;
  for (size_t b = 0; b < points.size(); ++b) {
    const Result want = run_kernel(cpu, vertices.subspan(shared ? 0 : b * pose_floats, pose_floats), points[b], params);
    const Result have{got[b].candidates, got[b].parents, 0};
    const Agreement a = compare_backends(want, have, params.epsilon);
    expect_agreement(a, what + " pose " + std::to_string(b));
    if (a.borderline == 0) {
      EXPECT_EQ(have.candidates.offsets, want.candidates.offsets) << what << " pose " << b;
    }
  }
}

std::vector<kernels::PointInTetResult> poisoned_results(size_t n) {
  return std::vector<kernels::PointInTetResult>(n, kernels::PointInTetResult{poisoned(), poisoned()});
}

std::vector<std::span<const float>> spans_of(const std::vector<std::vector<float>>& v) {
  return {v.begin(), v.end()};
}

TEST_F(PointInTetConformance, ABatchOfPosesIsOneSubmitAndMatchesTheCpuOracle) {
  const int n = 6;
  const Case c = make_case(51, n, 0.0f);
  const size_t pose_floats = c.mesh.vertices.size();
  const auto nv = uint32_t(pose_floats / 3);
  const kernels::TetBvh bvh = kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets);
  auto cpu = kernels::make_point_in_tet_cpu();
  cpu->set_mesh(c.mesh.tets, nv, bvh);
  // Seven poses: the grid jittered afresh per pose, with 0 to 3000 points (not multiples
  // of the workgroup size).
  const size_t counts[] = {361, 0, 3000, 65, 1, 777, 2049};
  std::vector<float> vertices;
  std::vector<std::vector<float>> points;
  std::mt19937 rng(52);
  std::uniform_real_distribution<float> u(-1, 1);
  for (size_t b = 0; b < std::size(counts); ++b) {
    for (float x : c.mesh.vertices) vertices.push_back(x + 0.4f * 0.02f * u(rng));
    points.push_back(more_points(c, n, counts[b], 53 + uint32_t(b)));
  }
  const kernels::PointInTetParams params;
  for (const uint32_t initial : {0u, 1u}) {  // 1: the poses' arrays overflow: a second submit
    kernels::PointInTetVkOptions options;
    options.initial_capacity = initial;
    auto gpu = kernels::make_point_in_tet_vk(options);
    gpu->set_mesh(c.mesh.tets, nv, bvh);
    std::vector<kernels::PointInTetResult> got = poisoned_results(points.size());
    const kernels::KernelTally before = gpu->tally();
    gpu->run_batch({vertices}, spans_of(points), params, {true, true}, got);
    const kernels::KernelTally run = gpu->tally() - before;
    size_t most = 0;  // the CPU's largest candidates-per-point ratio decides whether pose arrays overflow
    for (size_t b = 0; b < points.size(); ++b) {
      kernels::TetCandidates cand;
      cpu->run(std::span<const float>(vertices).subspan(b * pose_floats, pose_floats), points[b], params, &cand,
               nullptr);
      most = std::max(most, cand.tets.size() > 4 * cand.num_points() ? size_t(2) : size_t(1));
    }
    // The lists are read back in a submit of their own, once their lengths are known.
    EXPECT_EQ(kernels::point_in_tet_vk_stats(*gpu).submits, (initial == 1 ? 2u : uint32_t(most)) + 1);
    EXPECT_EQ(run.runs, 1u);
    EXPECT_EQ(run.submits, kernels::point_in_tet_vk_stats(*gpu).submits);
    expect_batch_matches(*cpu, vertices, pose_floats, points, got, params,
                         "batch, initial capacity " + std::to_string(initial));
    // Only the counts of the candidates and no parents: the same counts, nothing else.
    std::vector<kernels::PointInTetResult> counts_only = poisoned_results(points.size());
    gpu->run_batch({vertices}, spans_of(points), params, {false, false}, counts_only);
    for (size_t b = 0; b < points.size(); ++b) {
      EXPECT_EQ(counts_only[b].candidates.offsets, got[b].candidates.offsets) << "pose " << b;
      EXPECT_TRUE(counts_only[b].candidates.tets.empty() && counts_only[b].candidates.bary.empty());
      EXPECT_TRUE(counts_only[b].parents.offsets.empty());
    }
  }
}

// A grid case with the CPU oracle and the Vulkan kernel both set on its mesh.
struct BothBackends {
  Case c;
  std::unique_ptr<kernels::PointInTetKernel> cpu = kernels::make_point_in_tet_cpu(),
                                             gpu = kernels::make_point_in_tet_vk();
  BothBackends(uint32_t seed, int n, float jitter) : c(make_case(seed, n, jitter)) {
    const auto nv = uint32_t(c.mesh.vertices.size() / 3);
    const kernels::TetBvh bvh = kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets);
    cpu->set_mesh(c.mesh.tets, nv, bvh);
    gpu->set_mesh(c.mesh.tets, nv, bvh);
  }
};

TEST_F(PointInTetConformance, SharedVerticesGoUpOnceForTheBatch) {
  const int n = 5;
  BothBackends both(54, n, 0.5f);
  const Case& c = both.c;
  auto& cpu = both.cpu;
  auto& gpu = both.gpu;
  const std::vector<std::vector<float>> points = {more_points(c, n, 500, 55), more_points(c, n, 129, 56),
                                                  more_points(c, n, 1000, 57)};
  std::vector<kernels::PointInTetResult> got = poisoned_results(points.size());
  const kernels::KernelTally before = gpu->tally();
  gpu->run_batch({c.mesh.vertices}, spans_of(points), {}, {true, true}, got);
  const kernels::KernelTally run = gpu->tally() - before;
  EXPECT_EQ(run.bytes_up, c.mesh.vertices.size() * 4 + (500 + 129 + 1000) * 12);
  expect_batch_matches(*cpu, c.mesh.vertices, c.mesh.vertices.size(), points, got, {}, "shared vertices");
}

// Long candidate lists (embed_points_batch's margin pass: every tet a candidate, ~750 a
// point here) in a batch on shared vertices, sets partly empty, after a batch that used
// more slots: each point's list is the CPU oracle's, ascending. Sorting each tet into
// place as the traversal found it left holes in such lists on lavapipe (zeros in 6 784 of
// 8 191 entries); the shader now sorts after the traversal.
TEST_F(PointInTetConformance, LongCandidateListsMatchTheCpuOracle) {
  const int n = 5;
  BothBackends both(58, n, 0.5f);
  const Case& c = both.c;
  auto& cpu = both.cpu;
  auto& gpu = both.gpu;
  const std::vector<std::vector<float>> first = {more_points(c, n, 700, 59), more_points(c, n, 300, 60),
                                                 more_points(c, n, 900, 61), more_points(c, n, 40, 62)};
  std::vector<kernels::PointInTetResult> got = poisoned_results(first.size());
  gpu->run_batch({c.mesh.vertices}, spans_of(first), {}, {true, true}, got);
  expect_batch_matches(*cpu, c.mesh.vertices, c.mesh.vertices.size(), first, got, {}, "first batch");
  kernels::PointInTetParams wide;
  wide.epsilon = std::numeric_limits<float>::max();
  wide.margin = 0.08f;
  const std::vector<std::vector<float>> points = {{}, {}, more_points(c, n, 1, 63), {}, {}, {}, more_points(c, n, 11, 64),
                                                  {}, {}, {}};
  got = poisoned_results(points.size());
  gpu->run_batch({c.mesh.vertices}, spans_of(points), wide, {true, false}, got);
  size_t longest = 0;
  for (size_t b = 0; b < points.size(); ++b) {
    kernels::TetCandidates want;
    cpu->run(c.mesh.vertices, points[b], wide, &want, nullptr);
    ASSERT_EQ(got[b].candidates.offsets, want.offsets) << "set " << b;
    for (size_t p = 0; p + 1 < want.offsets.size(); ++p) longest = std::max<size_t>(longest, want.count(p));
    size_t wrong = 0;
    for (size_t i = 0; i < want.tets.size(); ++i) wrong += got[b].candidates.tets[i] != want.tets[i];
    EXPECT_EQ(wrong, 0u) << "set " << b << ": " << wrong << " of " << want.tets.size() << " entries differ";
  }
  EXPECT_GT(longest, 500u);  // lists this long
}

// Shared host vertices (the rest KDSM that the guard and Table 1 embed into, every run)
// are kept on the device with their boxes by margin: a run on the same vertices and margin
// sends only its points, and one whose vertices or margin differ gets boxes of its own.
// Each run against the CPU oracle on the same input; stale boxes would lose candidates of
// the moved mesh.
TEST_F(PointInTetConformance, KeptVerticesAndBoxesFollowTheVerticesAndTheMargin) {
  const int n = 6;
  BothBackends both(71, n, 0.4f);
  const Case& c = both.c;
  const std::vector<float> points = more_points(c, n, 600, 72);
  std::vector<float> moved = c.mesh.vertices;  // half a cell along x and a quarter along z
  for (size_t i = 0; i < moved.size(); i += 3) {
    moved[i] += 0.01f;
    moved[i + 2] -= 0.005f;
  }
  kernels::PointInTetParams wide;  // embed_points' margin pass: every tet whose padded box holds the point
  wide.margin = 0.03f;
  wide.epsilon = std::numeric_limits<float>::max();
  const uint64_t point_bytes = points.size() * 4, vertex_bytes = c.mesh.vertices.size() * 4;
  struct Step {
    const std::vector<float>* vertices;
    kernels::PointInTetParams params;
    uint64_t up;  // the vertices go up only when they differ from the kept ones
    const char* what;
  };
  const Step steps[] = {
      {&c.mesh.vertices, {}, vertex_bytes + point_bytes, "first"},
      {&c.mesh.vertices, {}, point_bytes, "the same again"},
      {&c.mesh.vertices, wide, point_bytes, "another margin"},
      {&moved, {}, vertex_bytes + point_bytes, "moved"},
      {&moved, wide, point_bytes, "moved, another margin"},
      {&c.mesh.vertices, wide, vertex_bytes + point_bytes, "back"},
      {&c.mesh.vertices, {}, point_bytes, "back, the first margin"},
  };
  // The answers differ between the meshes and between the margins, so stale boxes show.
  const Result rest = run_kernel(*both.cpu, c.mesh.vertices, points, {});
  const Result rest_wide = run_kernel(*both.cpu, c.mesh.vertices, points, wide);
  EXPECT_NE(rest.candidates.offsets, rest_wide.candidates.offsets);
  size_t differ = 0;
  for (const Step& step : steps) {
    const Result want = run_kernel(*both.cpu, *step.vertices, points, step.params);
    const kernels::KernelTally before = both.gpu->tally();
    const Result got = run_kernel(*both.gpu, *step.vertices, points, step.params);
    const kernels::KernelTally run = both.gpu->tally() - before;
    EXPECT_EQ(run.bytes_up, step.up) << step.what;
    EXPECT_EQ(got.candidates.offsets, want.candidates.offsets) << step.what;
    if (step.params.margin == 0) {
      expect_agreement(compare_backends(want, got, step.params.epsilon), step.what);
    } else {
      // The margin pass asks for candidates alone (embed_points). Its lists run to dozens a
      // point, and the device's parents of such lists differ from the CPU's on lavapipe
      // (its insertion sort in the prune, like the query's, is not kept in order there);
      // no stage asks for them.
      EXPECT_EQ(got.candidates.tets, want.candidates.tets) << step.what;
    }
    const Result& unmoved = step.params.margin == 0 ? rest : rest_wide;
    if (step.vertices == &moved) differ += want.candidates.offsets != unmoved.candidates.offsets;
  }
  EXPECT_EQ(differ, 2u);
}

// Method 1 asks for its parents' tets alone (it recomputes the chosen one's barycentrics in
// double): both backends return the same parents without barycentrics, and the device
// reads back none (16 bytes of room a candidate entry: 4 entries a point by default).
TEST_F(PointInTetConformance, ParentsWithoutTheirBarycentricsReadBackLess) {
  const int n = 6;
  BothBackends both(73, n, 0.4f);
  const Case& c = both.c;
  const std::vector<std::vector<float>> points = {more_points(c, n, 400, 74), more_points(c, n, 250, 75)};
  const kernels::PointInTetWant full{false, true, true}, tets_only{false, true, false};
  std::vector<kernels::PointInTetResult> cpu_full(2), cpu_tets(2), gpu_full = poisoned_results(2),
                                         gpu_tets = poisoned_results(2);
  both.cpu->run_batch({c.mesh.vertices}, spans_of(points), {}, full, cpu_full);
  both.cpu->run_batch({c.mesh.vertices}, spans_of(points), {}, tets_only, cpu_tets);
  const kernels::KernelTally t0 = both.gpu->tally();
  both.gpu->run_batch({c.mesh.vertices}, spans_of(points), {}, full, gpu_full);
  const kernels::KernelTally t1 = both.gpu->tally();
  both.gpu->run_batch({c.mesh.vertices}, spans_of(points), {}, tets_only, gpu_tets);
  const kernels::KernelTally t2 = both.gpu->tally();
  for (size_t b = 0; b < points.size(); ++b) {
    for (const auto* r : {&cpu_tets[b], &gpu_tets[b]}) {
      EXPECT_EQ(r->parents.offsets, cpu_full[b].parents.offsets) << "set " << b;
      EXPECT_EQ(r->parents.tets, cpu_full[b].parents.tets) << "set " << b;
      EXPECT_TRUE(r->parents.bary.empty()) << "set " << b;
    }
    EXPECT_EQ(gpu_full[b].parents.tets, cpu_full[b].parents.tets) << "set " << b;
    EXPECT_EQ(gpu_full[b].parents.bary.size(), cpu_full[b].parents.bary.size()) << "set " << b;
  }
  // What comes back is what was found, not the room made for it: the offsets, the parents'
  // counts and one tet a candidate entry (the prune leaves a point's parents at the start of
  // its candidates' range), and its barycentrics when asked.
  uint64_t entries = 0, offsets = 0;
  for (const auto& r : gpu_full) {
    entries += r.candidates.offsets.back();
    offsets += r.candidates.offsets.size();
  }
  EXPECT_EQ((t2 - t1).bytes_down, 4 * offsets + 4 * (400u + 250u) + 4 * entries);
  EXPECT_EQ((t1 - t0).bytes_down - (t2 - t1).bytes_down, 16 * entries);
}

// The LBS kernel's output read where it lies on the device: the query's answers are those
// of the skinned vertices, though the host span handed beside them is poison, and no
// vertex byte goes up.
TEST_F(PointInTetConformance, TheLbsOutputIsReadOnTheDevice) {
  const int n = 6;
  const Case c = make_case(58, n, 0.0f);
  const size_t pose_floats = c.mesh.vertices.size();
  const auto nv = uint32_t(pose_floats / 3);
  // Two joints blended along x; per pose a small random rotation and shift of each.
  std::vector<uint32_t> joints;
  std::vector<float> weights;
  for (uint32_t v = 0; v < nv; ++v) {
    const float w = std::clamp(c.mesh.vertices[3 * v] / (0.02f * n), 0.0f, 1.0f);
    joints.insert(joints.end(), {0u, 1u});
    weights.insert(weights.end(), {1.0f - w, w});
  }
  const uint32_t poses = 5;
  std::mt19937 rng(59);
  std::uniform_real_distribution<double> angle(-0.15, 0.15), shift(-0.01, 0.01);
  std::vector<float> transforms;
  for (uint32_t b = 0; b < poses * 2; ++b) {
    const Eigen::Matrix3d r = (Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitY()))
                                  .toRotationMatrix();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) transforms.push_back(float(r(i, j)));
      transforms.push_back(float(shift(rng)));
    }
  }
  auto lbs = kernels::make_lbs_vk();
  lbs->set_rig({c.mesh.vertices, joints, weights, 2, 2});
  std::vector<float> deformed(poses * pose_floats);
  lbs->run(transforms, {}, deformed);
  ASSERT_NE(lbs->device_output(), nullptr);
  EXPECT_EQ(lbs->device_output()->bytes(), deformed.size() * 4);

  const kernels::TetBvh bvh = kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets);
  auto cpu = kernels::make_point_in_tet_cpu();
  auto gpu = kernels::make_point_in_tet_vk();
  cpu->set_mesh(c.mesh.tets, nv, bvh);
  gpu->set_mesh(c.mesh.tets, nv, bvh);
  std::vector<std::vector<float>> points;
  size_t point_bytes = 0;
  for (uint32_t b = 0; b < poses; ++b) {
    points.push_back(more_points(c, n, 400 + 97 * b, 60 + b));
    point_bytes += points.back().size() * 4;
  }
  const std::vector<float> poison(deformed.size(), std::numeric_limits<float>::quiet_NaN());
  std::vector<kernels::PointInTetResult> got = poisoned_results(poses);
  const kernels::KernelTally before = gpu->tally();
  gpu->run_batch({poison, lbs->device_output()}, spans_of(points), {}, {true, true}, got);
  EXPECT_EQ((gpu->tally() - before).bytes_up, point_bytes);
  expect_batch_matches(*cpu, deformed, pose_floats, points, got, {}, "resident LBS output");
  size_t found = 0;
  for (const auto& r : got) found += r.parents.tets.size();
  EXPECT_GT(found, size_t(poses) * 300);  // most points are inside the skinned grid

  // The LBS output kept on the device (run_kept), no host copy at all: the same answers,
  // and the inverted tets counted there.
  lbs->run_kept(transforms);
  kernels::PointInTetWant counted{true, true};
  counted.inverted_tets = true;
  std::vector<kernels::PointInTetResult> kept = poisoned_results(poses);
  gpu->run_batch({{}, lbs->device_output()}, spans_of(points), {}, counted, kept);
  expect_batch_matches(*cpu, deformed, pose_floats, points, kept, {}, "kept LBS output");
  for (uint32_t b = 0; b < poses; ++b) {
    EXPECT_EQ(kept[b].inverted_tets,
              kernels::count_inverted_tets(c.mesh.tets, std::span(deformed).subspan(b * pose_floats, pose_floats)))
        << "pose " << b;
  }
  // The CPU backend has nothing to read there.
  EXPECT_THROW(cpu->run_batch({{}, lbs->device_output()}, spans_of(points), {}, counted, kept), Error);

  // A device array of the wrong size is refused, naming both sizes.
  const std::vector<float> one_pose(deformed.begin(), deformed.begin() + std::ptrdiff_t(pose_floats));
  try {
    gpu->run_batch({one_pose, lbs->device_output()}, spans_of(points), {}, {}, got);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_NE(e.message().find("device"), std::string::npos) << e.message();
  }
}

// The inverted-tet count on the device (tet_inverted.comp) is the CPU's count_inverted_tets:
// random tets over integer corners (many exactly flat, det = 0), the same with NaN corners,
// and corners a few float ulps off the integers, whose determinants round near zero in
// double, so a different order of operations or a fused multiply-add would count others.
TEST_F(PointInTetConformance, InvertedTetsCountedOnTheDeviceAreTheCpuCount) {
  std::mt19937 rng(91);
  std::uniform_int_distribution<int> coordinate(-3, 3);
  std::uniform_int_distribution<uint32_t> vertex(0, 199);
  std::uniform_real_distribution<float> ulps(-4e-7f, 4e-7f);
  std::vector<uint32_t> tets(4 * 3001);
  for (uint32_t& v : tets) v = vertex(rng);
  std::vector<float> integer(600);
  for (float& x : integer) x = float(coordinate(rng));
  std::vector<float> with_nan = integer, near = integer;
  with_nan[3 * 7 + 1] = with_nan[3 * 199] = std::numeric_limits<float>::quiet_NaN();
  for (float& x : near) x += ulps(rng) * (1.0f + std::abs(x));
  std::vector<float> vertices;
  for (const auto* v : {&integer, &with_nan, &near}) vertices.insert(vertices.end(), v->begin(), v->end());
  const kernels::TetBvh bvh = kernels::build_tet_bvh(near, tets);
  auto gpu = kernels::make_point_in_tet_vk();
  gpu->set_mesh(tets, 200, bvh);
  const std::vector<std::vector<float>> points = {{0.1f, 0.2f, 0.3f}, {0.5f, -0.5f, 1.5f}, {2, 2, 2, -1, 0, 1}};
  std::vector<kernels::PointInTetResult> got = poisoned_results(3);
  for (auto& r : got) r.inverted_tets = 123456;
  kernels::PointInTetWant want;
  want.inverted_tets = true;
  gpu->run_batch({vertices}, spans_of(points), {}, want, got);
  for (size_t b = 0; b < 3; ++b) {
    const size_t cpu = kernels::count_inverted_tets(tets, std::span(vertices).subspan(600 * b, 600));
    EXPECT_EQ(got[b].inverted_tets, cpu) << "pose " << b;
    EXPECT_GT(cpu, 1000u) << "pose " << b;  // flat and inverted both common
  }
  // Not asked: not counted.
  gpu->run_batch({vertices}, spans_of(points), {}, {}, got);
  for (const auto& r : got) EXPECT_EQ(r.inverted_tets, 0u);
}

TEST_F(PointInTetConformance, ArraysPastTheBindingLimitAreRefused) {
  kernels::PointInTetVkOptions options;
  options.max_binding_bytes = 1024;
  auto gpu = kernels::make_point_in_tet_vk(options);
  const Case c = make_case(43, 3, 0.0f);  // 162 tets: 2592 bytes of corner indices
  try {
    gpu->set_mesh(c.mesh.tets, uint32_t(c.mesh.vertices.size() / 3),
                  kernels::build_tet_bvh(c.mesh.vertices, c.mesh.tets));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUnsupported);
    EXPECT_NE(e.message().find("maxStorageBufferRange"), std::string::npos) << e.message();
  }
}

// The sample KDSM skinned in three sampled poses, 5000 points near it: jittered centroids
// of deformed tets, deformed vertices (many candidates each) and points around the body.
TEST_F(PointInTetConformance, SampleKdsmInSampledPosesMatchesTheCpuOracle) {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const kernels::LbsRig rig{k.tets.vertices, k.joints, k.weights, k.influences,
                            uint32_t(k.body.skeleton.size())};
  const kernels::TetBvh bvh = kernels::build_tet_bvh(k.tets.vertices, k.tets.tets);
  const auto nv = uint32_t(k.tets.num_vertices());
  auto cpu = kernels::make_point_in_tet_cpu();
  auto gpu = kernels::make_point_in_tet_vk();
  cpu->set_mesh(k.tets.tets, nv, bvh);
  gpu->set_mesh(k.tets.tets, nv, bvh);
  dataset::PoseSampler sampler(k.body.skeleton, 505);
  std::mt19937 rng(506);
  const kernels::PointInTetParams params;
  size_t pairs = 0, not_bit_equal = 0, borderline = 0, parents = 0;
  for (int pose = 0; pose < 3; ++pose) {
    std::vector<float> transforms;
    body::append_skinning_transforms(k.body.skeleton, sampler.next().pose, transforms);
    std::vector<float> v(k.tets.vertices.size());
    kernels::lbs_cpu(rig, transforms, {}, v);
    std::uniform_int_distribution<size_t> tet(0, k.tets.num_tets() - 1), vertex(0, nv - 1);
    std::uniform_real_distribution<float> jitter(-0.01f, 0.01f);
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
    for (uint32_t i = 0; i < nv; ++i) {
      lo = lo.cwiseMin(Eigen::Vector3f(&v[3 * i]));
      hi = hi.cwiseMax(Eigen::Vector3f(&v[3 * i]));
    }
    std::vector<float> points;
    for (int i = 0; i < 5000; ++i) {
      Eigen::Vector3f p;
      if (i < 4000) {
        const uint32_t* t = &k.tets.tets[4 * tet(rng)];
        p.setZero();
        for (int c = 0; c < 4; ++c) p += Eigen::Vector3f(&v[3 * t[c]]) / 4;
        p += Eigen::Vector3f(jitter(rng), jitter(rng), jitter(rng));
      } else if (i < 4500) {
        p = Eigen::Vector3f(&v[3 * vertex(rng)]);
      } else {
        std::uniform_real_distribution<float> x(lo.x(), hi.x()), y(lo.y(), hi.y()),
            z(lo.z(), hi.z());
        p = {x(rng), y(rng), z(rng)};
      }
      points.insert(points.end(), {p.x(), p.y(), p.z()});
    }
    const auto t0 = std::chrono::steady_clock::now();
    const Result want = run_kernel(*cpu, v, points, params);
    const auto t1 = std::chrono::steady_clock::now();
    const Result got = run_kernel(*gpu, v, points, params);
    const auto t2 = std::chrono::steady_clock::now();
    const Agreement a = compare_backends(want, got, params.epsilon);
    expect_agreement(a, "pose " + std::to_string(pose));
    if (a.borderline == 0) {
      EXPECT_EQ(got.candidates.offsets, want.candidates.offsets);
    }
    // Candidates alone (no pruning asked for): the same lists as with the pruning.
    kernels::TetCandidates only = poisoned();
    gpu->run(v, points, params, &only, nullptr);
    EXPECT_EQ(only.offsets, got.candidates.offsets) << "pose " << pose;
    EXPECT_EQ(only.tets, got.candidates.tets) << "pose " << pose;
    pairs += a.pairs;
    not_bit_equal += a.bary_not_bit_equal;
    borderline += a.borderline;
    parents += want.parents.tets.size();
    using ms = std::chrono::duration<double, std::milli>;
    std::cout << "[ report   ] pose " << pose << ": " << a.pairs << " candidates, "
              << want.parents.tets.size() << " parents; cpu " << ms(t1 - t0).count()
              << " ms, vulkan " << ms(t2 - t1).count() << " ms wall, " << got.ms << " ms device, "
              << kernels::point_in_tet_vk_stats(*gpu).submits << " submit(s)\n";
  }
  EXPECT_GT(pairs, 15000u);
  EXPECT_GT(parents, 5000u);
  std::cout << "[ report   ] sample: " << pairs << " pairs, " << borderline << " borderline, "
            << not_bit_equal << " not bit-equal\n";
}

// The case: the sample's ground-truth cloth (the drape) in 20 sampled poses, its
// vertices queried against the deformed sample KDSM on both backends.
TEST_F(PointInTetConformance, SampleGtClothIn20PosesMatchesTheCpuOracle) {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const sample::Tshirt shirt = sample::make_tshirt({}, k.body);
  const cloth::DrapeRig drape(k, shirt.vertices, shirt.triangles);
  dataset::PoseSampler sampler(k.body.skeleton, 2020);
  std::vector<body::Pose> poses;
  for (int i = 0; i < 20; ++i) poses.push_back(sampler.next().pose);
  std::vector<std::vector<float>> gt(poses.size());
  cloth::run_drape(drape, {}, poses, 0, [&](size_t i, cloth::DrapeResult&& r) { gt[i] = r.positions; });
  const kernels::LbsRig rig{k.tets.vertices, k.joints, k.weights, k.influences,
                            uint32_t(k.body.skeleton.size())};
  const kernels::TetBvh bvh = kernels::build_tet_bvh(k.tets.vertices, k.tets.tets);
  const auto nv = uint32_t(k.tets.num_vertices());
  auto cpu = kernels::make_point_in_tet_cpu();
  auto gpu = kernels::make_point_in_tet_vk();
  cpu->set_mesh(k.tets.tets, nv, bvh);
  gpu->set_mesh(k.tets.tets, nv, bvh);
  const kernels::PointInTetParams params;
  size_t pairs = 0, borderline = 0, not_bit_equal = 0, several = 0;
  for (size_t pose = 0; pose < poses.size(); ++pose) {
    ASSERT_EQ(gt[pose].size(), shirt.vertices.size());
    std::vector<float> transforms;
    body::append_skinning_transforms(k.body.skeleton, poses[pose], transforms);
    std::vector<float> v(k.tets.vertices.size());
    kernels::lbs_cpu(rig, transforms, {}, v);
    const Result want = run_kernel(*cpu, v, gt[pose], params);
    const Result got = run_kernel(*gpu, v, gt[pose], params);
    const Agreement a = compare_backends(want, got, params.epsilon);
    expect_agreement(a, "pose " + std::to_string(pose));
    pairs += a.pairs;
    borderline += a.borderline;
    not_bit_equal += a.bary_not_bit_equal;
    for (size_t p = 0; p < want.parents.num_points(); ++p) several += want.parents.count(p) > 1;
  }
  EXPECT_GT(pairs, 100000u);
  EXPECT_GT(several, 100u);  // overlapping deformed tets: the pruning has work to do
  std::cout << "[ report   ] 20 GT poses: " << pairs << " pairs, " << several
            << " vertices with several parents, " << borderline << " borderline, "
            << not_bit_equal << " not bit-equal\n";
}

// generate's device path (MethodsRunner::prepare): a chunk's KDSM skinning in one LBS run
// and its Method 1 queries in one batch reading the skinned KDSM on the device. The methods
// per pose are those of the runner that skins and queries pose by pose, bit for bit, and
// the chunk took one LBS submit and one point-in-tet submit for Method 1. The batch's host
// stages (Method 1's choice, Method 2's frames) run on three threads, the other runner's on
// one: the results do not depend on it.
TEST_F(PointInTetConformance, ASampleChunkPreparedOnTheDeviceGivesTheSameMethods) {
  const build::Kdsm& k = test::mannequin_kdsm_model();
  const sample::Tshirt shirt = sample::make_tshirt({}, k.body);
  const cloth::DrapeRig drape(k, shirt.vertices, shirt.triangles);
  dataset::PoseSampler sampler(k.body.skeleton, 2021);
  std::vector<body::Pose> poses;
  for (int i = 0; i < 5; ++i) poses.push_back(sampler.next().pose);
  std::vector<std::vector<float>> gt(poses.size());
  cloth::run_drape(drape, {}, poses, 0, [&](size_t i, cloth::DrapeResult&& r) { gt[i] = r.positions; });
  kernels::Kernels batched = kernels::make_kernels({kernels::Backend::kVulkan});
  kernels::Kernels single = kernels::make_kernels({kernels::Backend::kVulkan});
  embed::MethodsRunner a(k, shirt.vertices, shirt.triangles, batched);
  embed::MethodsRunner b(k, shirt.vertices, shirt.triangles, single);
  std::vector<const body::Pose*> chunk;
  std::vector<std::span<const float>> gts;
  std::vector<uint64_t> indices;
  for (size_t i = 0; i < poses.size(); ++i) {
    chunk.push_back(&poses[i]);
    gts.emplace_back(gt[i]);
    indices.push_back(100 + i);
  }
  a.set_host_threads(3);
  a.prepare(chunk, gts, indices);
  const kernels::KernelTally lbs = batched.lbs->tally();
  kernels::KernelTally query, guard;  // the hybrid's guard queries the same kernel, its own stage
  for (const kernels::StageTally& st : a.stages()) {
    if (st.stage == "Method 1 point-in-tet (refit, query, pruning)") query = st.tally;
    if (st.stage == "Hybrid guard embedding (point-in-tet)") guard = st.tally;
  }
  EXPECT_LE(guard.runs, 7u);  // for the whole chunk: the first pass and at most six margins
  // One skinning of the batch, kept on the device (nothing of it down); then one read of the
  // parents' corners and one of the guard's, each for the whole batch: a fraction of the
  // skinned KDSM comes back.
  const kernels::KernelTally reads = batched.lbs->read_tally();
  EXPECT_EQ(lbs.runs, 1u);
  EXPECT_EQ(lbs.submits, 1u);
  EXPECT_EQ(lbs.bytes_down, 0u);
  EXPECT_GE(reads.runs, 1u);
  EXPECT_LE(reads.runs, 2u);
  EXPECT_EQ(reads.submits, reads.runs);
  const uint64_t skinned_bytes = poses.size() * k.tets.vertices.size() * 4;
  EXPECT_GT(reads.bytes_down, 0u);
  EXPECT_LT(reads.bytes_down, skinned_bytes / 4);
  std::printf("skinned KDSM down: %llu of %llu bytes\n", (unsigned long long)reads.bytes_down,
              (unsigned long long)skinned_bytes);
  EXPECT_EQ(query.runs, 1u);
  EXPECT_LE(query.submits, 2u);
  EXPECT_GT(query.bytes_up, 0u);
  // The skinned KDSM did not go back up: only the ground truth's points did (and a zeroed
  // inverted-tet counter a pose).
  EXPECT_EQ(query.bytes_up, poses.size() * (shirt.vertices.size() * 4 + 4));
  for (size_t i = 0; i < poses.size(); ++i) {
    const bool errors = i < 2;
    if (i == 1) {
      // A pose run() skins itself takes the LBS from the kept batch: the prepared poses
      // after it that still read corners (Table 1's) are skinned again, whole.
      const embed::PoseMethods x = a.run(poses[4], gt[4], 999, true);
      const embed::PoseMethods y = b.run(poses[4], gt[4], 999, true);
      EXPECT_EQ(x.table.serialize(), y.table.serialize());
    }
    const embed::PoseMethods x = a.run(poses[i], gt[i], 100 + i, errors);
    const embed::PoseMethods y = b.run(poses[i], gt[i], 100 + i, errors);
    const std::string what = "pose " + std::to_string(i);
    EXPECT_EQ(x.method1.parent, y.method1.parent) << what;
    EXPECT_TRUE(same_bits(x.method1.parent_bary.data(), y.method1.parent_bary.data(), y.method1.parent_bary.size()))
        << what;
    EXPECT_EQ(x.method1.parents.offsets, y.method1.parents.offsets) << what;
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(x.method1.stats.candidates[c], y.method1.stats.candidates[c]) << what;
      EXPECT_EQ(x.method1.stats.parents[c], y.method1.stats.parents[c]) << what;
    }
    EXPECT_EQ(x.method1.stats.largest_list, y.method1.stats.largest_list) << what;
    EXPECT_EQ(x.method1.stats.inverted_tets, y.method1.stats.inverted_tets) << what;
    ASSERT_EQ(x.method2.d.size(), y.method2.d.size());
    EXPECT_TRUE(same_bits(x.method2.d.data(), y.method2.d.data(), y.method2.d.size())) << what;
    ASSERT_EQ(x.hybrid.d.size(), y.hybrid.d.size());
    EXPECT_TRUE(same_bits(x.hybrid.d.data(), y.hybrid.d.data(), y.hybrid.d.size())) << what;
    EXPECT_EQ(x.table.serialize(), y.table.serialize()) << what;
  }
  // run() took the prepared skinnings: beyond the batch's, pose 999's own skinning and pose
  // 1's again (whole), and at most pose 0's read of Table 1's corners.
  EXPECT_EQ(batched.lbs->tally().runs, lbs.runs + 2);
  EXPECT_LE(batched.lbs->read_tally().runs, reads.runs + 1);
  EXPECT_LT(batched.lbs->tally().bytes_down + batched.lbs->read_tally().bytes_down, skinned_bytes / 2);
  for (const kernels::StageTally& row : a.stages()) {
    if (row.stage == "body skinning (LBS)") {  // the batch's, and pose 999's
      EXPECT_EQ(row.tally.runs, 2u);
      EXPECT_EQ(row.tally.submits, 2u);
    }
  }
  EXPECT_EQ(single.lbs->tally().runs, poses.size() + 1);
  EXPECT_EQ(a.table().serialize(), b.table().serialize());
  // Table 1's rest embeddings: three point sets per evaluated pose in one batch per pass.
  EXPECT_LT(batched.point_in_tet->tally().submits, single.point_in_tet->tally().submits);
}

}  // namespace
}  // namespace kdsm
