// Point-in-tet candidates and pruning (kernels/point_in_tet.h) against a brute-force oracle:
// every point against every tet in double, on small Kuhn-split grids deformed until tets
// overlap and invert, with points on faces, edges and vertices and just outside the mesh.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <set>

#include "error.h"
#include "point_in_tet.h"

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
      kernels::TetCandidates got;
      const kernels::PointInTetParams params;
      k->run(c.mesh.vertices, c.points, params, &got, nullptr);
      expect_matches_brute_force(c, params, got, &borderline);
      pairs += got.tets.size();
    }
  }
  EXPECT_GT(pairs, 1000u);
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

}  // namespace
}  // namespace kdsm
