// Tet vertex skinning weights (src/skinning/tet_weights.h) on the mannequin's KDSM.
#include <gtest/gtest.h>

#include <algorithm>

#include "levelset/level_set.h"
#include "sample/mannequin.h"
#include "skinning/tet_weights.h"
#include "tests/kdsm_fixture.h"
#include "tetmesh/red_green.h"

namespace kdsm {
namespace {

using Built = test::MannequinKdsm;
const Built& built() { return test::mannequin_kdsm(); }

std::vector<double> dense(const Built& b, size_t v) {
  std::vector<double> w(b.body.skeleton.size(), 0.0);
  const uint32_t k = b.weights.influences;
  for (uint32_t i = 0; i < k; ++i) w[b.weights.joints[v * k + i]] += b.weights.weights[v * k + i];
  return w;
}

TEST(TetWeights, RowsAreNonNegativeSumToOneAndKeepK) {
  const Built& b = built();
  ASSERT_EQ(b.weights.influences, 4u);
  ASSERT_EQ(b.weights.weights.size(), b.mesh.num_vertices() * 4);
  EXPECT_GT(b.weights.near_vertices, 0u);
  EXPECT_GT(b.weights.harmonic_vertices, 0u);
  std::printf("tet weights: %zu near-surface, %zu harmonic vertices\n", b.weights.near_vertices,
              b.weights.harmonic_vertices);
  for (size_t v = 0; v < b.mesh.num_vertices(); ++v) {
    double sum = 0.0;
    for (uint32_t k = 0; k < 4; ++k) {
      const float w = b.weights.weights[v * 4 + k];
      ASSERT_GE(w, 0.0f);
      if (k > 0) {
        ASSERT_LE(w, b.weights.weights[v * 4 + k - 1]);  // decreasing
      }
      sum += w;
    }
    ASSERT_NEAR(sum, 1.0, 1e-5);
  }
}

TEST(TetWeights, NeighbouringVerticesDifferLittleAroundTheBodySurface) {
  // Where cloth lives (−1 cm < φ < δ). Deeper inside, nearest-surface weights jump across
  // the medial surfaces by design (DESIGN.md §4); nothing is embedded there.
  const Built& b = built();
  auto in_band = [&](uint32_t v) {
    const double phi = b.ls.phi.sample(Eigen::Map<const Eigen::Vector3f>(&b.mesh.vertices[3 * v]).cast<double>());
    return phi > -0.01 && phi < b.ls.thickness;
  };
  // Roughness = L1 change of the weight vector per metre along an edge. The tet weights
  // near the surface come from the body's weights, so they should be about as smooth.
  struct Roughness {
    double mean = 0, max = 0;
    size_t edges = 0;
  };
  auto add = [](Roughness& r, const std::vector<double>& a, const std::vector<double>& c, double len) {
    double l1 = 0.0;
    for (size_t j = 0; j < a.size(); ++j) l1 += std::abs(a[j] - c[j]);
    r.mean += l1 / len;
    r.max = std::max(r.max, l1 / len);
    ++r.edges;
  };
  Roughness tets, surface;
  for (size_t t = 0; t < b.mesh.num_tets(); ++t) {
    const uint32_t va = b.mesh.tets[4 * t], vb = b.mesh.tets[4 * t + 1];
    if (!in_band(va) || !in_band(vb)) continue;
    const double len = (Eigen::Map<const Eigen::Vector3f>(&b.mesh.vertices[3 * va]) -
                        Eigen::Map<const Eigen::Vector3f>(&b.mesh.vertices[3 * vb])).norm();
    add(tets, dense(b, va), dense(b, vb), len);
  }
  const body::BodyMesh& bm = b.body.mesh;
  auto body_dense = [&](uint32_t v) {
    std::vector<double> w(b.body.skeleton.size(), 0.0);
    for (uint32_t i = 0; i < body::kBodyInfluences; ++i) w[bm.joints[v * 8 + i]] += bm.weights[v * 8 + i];
    return w;
  };
  for (size_t f = 0; f < bm.num_triangles(); ++f) {
    const uint32_t va = bm.triangles[3 * f], vb = bm.triangles[3 * f + 1];
    const double len = (Eigen::Map<const Eigen::Vector3f>(&bm.vertices[3 * va]) -
                        Eigen::Map<const Eigen::Vector3f>(&bm.vertices[3 * vb])).norm();
    if (len > 1e-6) add(surface, body_dense(va), body_dense(vb), len);
  }
  tets.mean /= double(tets.edges);
  surface.mean /= double(surface.edges);
  std::printf("weight roughness (L1 per metre): tets in band mean %.2f max %.1f; body surface "
              "mean %.2f max %.1f\n", tets.mean, tets.max, surface.mean, surface.max);
  EXPECT_LT(tets.mean, 1.5 * surface.mean);
  EXPECT_LT(tets.max, 2.0 * surface.max);
}

TEST(TetWeights, LimbsFollowTheirJointsAndTheArmpitBlends) {
  const Built& b = built();
  const body::Skeleton& s = b.body.skeleton;
  auto weights_at = [&](const Eigen::Vector3d& p) {
    size_t best = 0;
    double d = INFINITY;
    for (size_t v = 0; v < b.mesh.num_vertices(); ++v) {
      const double dv = (Eigen::Map<const Eigen::Vector3f>(&b.mesh.vertices[3 * v]).cast<double>() - p).norm();
      if (dv < d) {
        d = dv;
        best = v;
      }
    }
    return dense(b, best);
  };
  // 3 cm outside the middle of the left forearm: the forearm dominates.
  const auto forearm = weights_at({0.58, 1.45 + 0.035 + 0.03, 0});
  EXPECT_GT(forearm[size_t(s.find("LeftForeArm"))], 0.6);
  // In the air under the left armpit, 3 cm from the chest and from the arm: a blend of
  // upper arm and shoulder/torso weights, no single joint taking it all.
  const auto armpit = weights_at({0.20, 1.36, 0});
  const double arm = armpit[size_t(s.find("LeftArm"))];
  EXPECT_GT(arm, 0.1);
  EXPECT_LT(arm, 0.9);
  EXPECT_LT(*std::max_element(armpit.begin(), armpit.end()), 0.9);
}

TEST(TetWeights, AShellLeavesTheInteriorHarmonicAndSmoother) {
  // TetWeightsConfig::shell: only −shell < φ < near_distance takes the nearest surface's
  // weights; deeper vertices join the harmonic solve. A coarse KDSM keeps it quick.
  const body::Body body = sample::make_mannequin();
  levelset::LevelSetConfig lc;
  lc.spacing = 0.02;
  lc.thickness = 0.06;
  const levelset::LevelSet ls = levelset::run_level_set(lc, body);
  tetmesh::RedGreenConfig rc;
  rc.fine_cube = 0.04;
  rc.levels = 2;
  const tetmesh::TetMesh mesh = tetmesh::run_red_green(rc, ls, nullptr);
  skinning::TetWeightsConfig plain, shelled;
  plain.influences = shelled.influences = 8;
  shelled.near_distance = 0.0;
  shelled.shell = 0.01;
  const skinning::TetWeights a = skinning::run_tet_weights(plain, mesh, body, ls);
  const skinning::TetWeights b = skinning::run_tet_weights(shelled, mesh, body, ls);
  std::vector<double> phi(mesh.num_vertices());
  size_t in_shell = 0, inside = 0;
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    phi[v] = ls.phi.sample(Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * v]).cast<double>());
    in_shell += phi[v] > -shelled.shell && phi[v] < 0.0;
    inside += phi[v] < plain.near_distance;
  }
  EXPECT_EQ(b.near_vertices, in_shell);
  EXPECT_EQ(a.near_vertices, inside);
  ASSERT_LT(in_shell, inside);
  // The harmonic solve minimises the weights' Dirichlet energy Σ_edges ‖w_a − w_b‖² / len²
  // given its fixed vertices. Freeing the interior can only lower it (up to the K kept),
  // and it is the interior's jumps across medial surfaces it removes: the energy of the
  // edges deeper than the shell must fall.
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  for (size_t t = 0; t < mesh.num_tets(); ++t) {
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        const uint32_t va = mesh.tets[4 * t + size_t(i)], vb = mesh.tets[4 * t + size_t(j)];
        edges.emplace_back(std::min(va, vb), std::max(va, vb));
      }
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  auto energy = [&](const skinning::TetWeights& w, bool interior) {
    double e = 0.0;
    for (const auto& [va, vb] : edges) {
      if (interior && (phi[va] > -shelled.shell || phi[vb] > -shelled.shell)) continue;
      std::vector<double> da(body.skeleton.size(), 0.0), db = da;
      for (uint32_t k = 0; k < 8; ++k) {
        da[w.joints[va * 8 + k]] += w.weights[va * 8 + k];
        db[w.joints[vb * 8 + k]] += w.weights[vb * 8 + k];
      }
      double d2 = 0.0;
      for (size_t k = 0; k < da.size(); ++k) d2 += (da[k] - db[k]) * (da[k] - db[k]);
      e += d2 / (Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * va]) -
                 Eigen::Map<const Eigen::Vector3f>(&mesh.vertices[3 * vb])).squaredNorm();
    }
    return e;
  };
  const double ea = energy(a, false), eb = energy(b, false), ia = energy(a, true), ib = energy(b, true);
  std::printf("weights' Dirichlet energy: all edges %.4g → %.4g with a 1 cm shell; interior edges %.4g → %.4g\n", ea,
              eb, ia, ib);
  EXPECT_LT(eb, ea);
  EXPECT_LT(ib, 0.5 * ia);
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    double sum = 0.0;
    for (uint32_t k = 0; k < 8; ++k) sum += b.weights[v * 8 + k];
    ASSERT_NEAR(sum, 1.0, 1e-5);
  }
}

}  // namespace
}  // namespace kdsm
