// The built-in mannequin (src/sample/mannequin.h): a closed, outward-oriented surface on its
// implicit, human proportions, smooth weights, determinism.
#include <gtest/gtest.h>

#include <map>
#include <random>

#include "sample/mannequin.h"

namespace kdsm {
namespace {

const body::Body& mannequin() {
  static const body::Body b = sample::make_mannequin();
  return b;
}

Eigen::Vector3d vertex(const body::BodyMesh& m, size_t v) {
  return Eigen::Map<const Eigen::Vector3f>(&m.vertices[3 * v]).cast<double>();
}

TEST(Mannequin, SurfaceIsClosedManifoldAndOutwardOriented) {
  const body::BodyMesh& m = mannequin().mesh;
  ASSERT_GT(m.num_triangles(), 10000u);
  // Each directed edge exactly once and its reverse exactly once: closed, manifold along
  // edges, consistently oriented.
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (size_t f = 0; f < m.num_triangles(); ++f) {
    for (int e = 0; e < 3; ++e) {
      ++directed[{m.triangles[3 * f + e], m.triangles[3 * f + (e + 1) % 3]}];
    }
  }
  size_t bad = 0;
  for (const auto& [edge, count] : directed) {
    const auto reverse = directed.find({edge.second, edge.first});
    if (count != 1 || reverse == directed.end() || reverse->second != 1) ++bad;
  }
  EXPECT_EQ(bad, 0u);
  // Outward: the enclosed signed volume is positive, and a human's (60–80 litres).
  double volume = 0.0;
  for (size_t f = 0; f < m.num_triangles(); ++f) {
    const Eigen::Vector3d a = vertex(m, m.triangles[3 * f]), b = vertex(m, m.triangles[3 * f + 1]),
                          c = vertex(m, m.triangles[3 * f + 2]);
    volume += a.dot(b.cross(c)) / 6.0;
  }
  EXPECT_GT(volume, 0.045);
  EXPECT_LT(volume, 0.090);
  std::printf("mannequin: %zu vertices, %zu triangles, %.1f litres\n", m.num_vertices(),
              m.num_triangles(), volume * 1000);
}

TEST(Mannequin, HumanProportionsInTPose) {
  const auto box = body::bounds(mannequin().mesh);
  EXPECT_NEAR(box[4], 1.75, 0.01);  // top of the head
  EXPECT_NEAR(box[1], 0.0, 0.02);   // soles
  EXPECT_NEAR(box[3] - box[0], 1.72, 0.05);  // fingertip to fingertip ≈ height
  EXPECT_LT(box[5] - box[2], 0.40);
  EXPECT_NEAR(box[3], -box[0], 1e-3);  // symmetric about x = 0
}

TEST(Mannequin, VerticesLieOnTheImplicit) {
  const body::BodyMesh& m = mannequin().mesh;
  double worst = 0.0;
  for (size_t v = 0; v < m.num_vertices(); ++v) {
    worst = std::max(worst, std::abs(sample::mannequin_distance(vertex(m, v))));
  }
  EXPECT_LT(worst, 2e-4);  // float storage of a vertex is ~1e-7 m; projection converges
}

TEST(Mannequin, ImplicitDistanceAgreesWithTheMesh) {
  // For points near the body, |φ(p)| is the distance to the surface: it cannot exceed the
  // distance to the nearest mesh vertex, and the nearest vertex is at most ~h farther
  // than the surface (plus the smooth union's k/4 in blends).
  const body::BodyMesh& m = mannequin().mesh;
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<size_t> pick(0, m.num_vertices() - 1);
  std::uniform_real_distribution<double> offset(-0.04, 0.04);
  const double h = 0.01, slack = sample::kMannequinBlend / 4 + 1e-3;
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Vector3d p = vertex(m, pick(rng)) + Eigen::Vector3d(offset(rng), offset(rng), offset(rng));
    const double phi = sample::mannequin_distance(p);
    double nearest = INFINITY;
    for (size_t v = 0; v < m.num_vertices(); ++v) nearest = std::min(nearest, (vertex(m, v) - p).norm());
    ASSERT_LE(std::abs(phi), nearest + slack) << p.transpose();
    ASSERT_LE(nearest, std::abs(phi) + h + slack) << p.transpose();
  }
  // Sign: the spine is inside, a point beside the hip and one above the head outside.
  EXPECT_LT(sample::mannequin_distance({0, 1.2, 0}), -0.03);
  EXPECT_GT(sample::mannequin_distance({0.5, 1.0, 0}), 0.1);
  EXPECT_GT(sample::mannequin_distance({0, 1.9, 0}), 0.1);
}

TEST(Mannequin, WeightsAreSmoothAndSumToOne) {
  const body::BodyMesh& m = mannequin().mesh;
  for (size_t v = 0; v < m.num_vertices(); ++v) {
    double sum = 0.0;
    for (uint32_t k = 0; k < body::kBodyInfluences; ++k) {
      ASSERT_GE(m.weights[v * 8 + k], 0.0f);
      sum += m.weights[v * 8 + k];
    }
    ASSERT_NEAR(sum, 1.0, 1e-5) << v;
  }
  // Neighbours along mesh edges (≤ ~1.5 cm apart) carry nearly the same weights.
  const size_t joints = mannequin().skeleton.size();
  auto dense = [&](uint32_t v) {
    std::vector<double> w(joints, 0.0);
    for (uint32_t k = 0; k < body::kBodyInfluences; ++k) w[m.joints[v * 8 + k]] += m.weights[v * 8 + k];
    return w;
  };
  double worst = 0.0;
  for (size_t f = 0; f < m.num_triangles(); f += 7) {
    const auto a = dense(m.triangles[3 * f]), b = dense(m.triangles[3 * f + 1]);
    double l1 = 0.0;
    for (size_t j = 0; j < joints; ++j) l1 += std::abs(a[j] - b[j]);
    worst = std::max(worst, l1);
  }
  EXPECT_LT(worst, 0.35);
  // The left hand follows the left hand joint, the head the head.
  const int hand = mannequin().skeleton.find("LeftHand");
  uint32_t j[4];
  float w[4];
  sample::mannequin_weights({0.80, 1.45, 0}, 4, j, w);
  EXPECT_EQ(int(j[0]), hand);
  EXPECT_GT(w[0], 0.5f);
}

TEST(Mannequin, IsDeterministic) {
  const body::Body a = sample::make_mannequin({0.02, 4});
  const body::Body b = sample::make_mannequin({0.02, 4});
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);
  EXPECT_EQ(a.mesh.triangles, b.mesh.triangles);
  EXPECT_EQ(a.mesh.weights, b.mesh.weights);
}

}  // namespace
}  // namespace kdsm
