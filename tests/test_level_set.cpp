// Level set of the body (src/levelset/level_set.h): the mannequin against its implicit,
// ybot's sign at known inside and outside points.
#include <gtest/gtest.h>

#include <filesystem>

#include "base/error.h"
#include "body/gltf_import.h"
#include "levelset/level_set.h"
#include "sample/mannequin.h"

namespace kdsm {
namespace {

const body::Body& mannequin() {
  static const body::Body b = sample::make_mannequin();
  return b;
}

TEST(LevelSet, MannequinMatchesItsImplicitInTheBandWithTheRightSign) {
  levelset::LevelSetConfig config;  // 1 cm grid, upper-body region, δ = 4 cm
  const levelset::LevelSet ls = levelset::run_level_set(config, mannequin());
  const levelset::Grid3& g = ls.phi;
  ASSERT_GT(g.values.size(), 100000u);
  double worst_band = 0.0, worst_exact = 0.0;
  Eigen::Vector3d worst_at = Eigen::Vector3d::Zero();
  size_t sign_errors = 0, checked = 0, band_nodes = 0, interior_errors = 0;
  const double band = config.thickness + config.margin;
  for (int k = 0; k < g.dims.z(); ++k) {
    for (int j = 0; j < g.dims.y(); ++j) {
      for (int i = 0; i < g.dims.x(); ++i) {
        const double exact = sample::mannequin_distance(g.node(i, j, k));
        const double phi = g.at(i, j, k);
        // The mesh lies within ~0.5 mm of the implicit: only nodes nearer than 2 mm can
        // legitimately differ in sign.
        if (std::abs(exact) > 0.002) {
          ++checked;
          sign_errors += (phi < 0) != (exact < 0);
        }
        // Inside, where pieces overlap, the union's min() underestimates the depth: the true
        // φ can only be deeper.
        if (exact < 0 && phi > exact + config.spacing) ++interior_errors;
        // Outside, min() of exact distances is the exact distance of the union.
        if (exact >= 0 && exact < band) {
          ++band_nodes;
          if (std::abs(phi - exact) > worst_band) {
            worst_band = std::abs(phi - exact);
            worst_at = g.node(i, j, k);
            worst_exact = exact;
          }
        }
      }
    }
  }
  EXPECT_EQ(sign_errors, 0u) << "of " << checked;
  EXPECT_EQ(interior_errors, 0u);
  // Outside, the implicit is the exact distance within k/4 = 5 mm in the blends.
  EXPECT_LE(worst_band, config.spacing)
      << band_nodes << " band nodes; worst at " << worst_at.transpose() << " exact " << worst_exact;
  std::printf("mannequin level set: %d×%d×%d nodes, max |φ − exact| in band %.2f mm\n",
              g.dims.x(), g.dims.y(), g.dims.z(), worst_band * 1000);
  // The region is the upper body: arms to the wrists, not the legs or the hands' tips.
  EXPECT_GT(ls.region_min.y(), 0.6);
  EXPECT_LT(ls.region_max.x(), 0.86);
  EXPECT_GT(ls.region_max.x(), 0.65);
}

// The project's sign against OpenVDB's on closed bodies: they must agree away from the
// surface (OpenVDB's flood fill is right for closed pieces).
size_t sign_disagreements(const body::Body& b, size_t* checked) {
  levelset::LevelSetConfig mine, vdb;
  vdb.sign = levelset::SignMethod::kOpenVdb;
  const levelset::LevelSet a = levelset::run_level_set(mine, b), c = levelset::run_level_set(vdb, b);
  size_t differ = 0;
  *checked = 0;
  for (size_t i = 0; i < a.phi.values.size(); ++i) {
    // One piece: the same OpenVDB magnitudes. Several: min() over pieces mixes them.
    if (b.pieces.size() == 1) {
      EXPECT_EQ(std::abs(a.phi.values[i]), std::abs(c.phi.values[i]));
    }
    if (std::abs(a.phi.values[i]) < 0.5 * a.phi.spacing) continue;
    ++*checked;
    differ += (a.phi.values[i] < 0) != (c.phi.values[i] < 0);
  }
  return differ;
}

TEST(LevelSet, WindingSignAgreesWithOpenVdbOnTheClosedMannequin) {
  size_t checked = 0;
  EXPECT_EQ(sign_disagreements(mannequin(), &checked), 0u) << "of " << checked;
  EXPECT_GT(checked, 100000u);
}

TEST(LevelSet, BadRegionIsRejected) {
  levelset::LevelSetConfig config;
  config.region_joints = {"Tail"};
  EXPECT_THROW(levelset::run_level_set(config, mannequin()), Error);
}

std::filesystem::path ybot_path() {
  const std::filesystem::path p =
      std::filesystem::path(__FILE__).parent_path() / ".." / ".." / "shared" / "assets" / "ybot.glb";
  return std::filesystem::exists(p) ? p : std::filesystem::path();
}

TEST(LevelSet, YbotSignInsideAtItsJointsAndOutsideBeyondIt) {
  if (ybot_path().empty()) GTEST_SKIP() << "../shared/assets/ybot.glb not found";
  const body::Body b = body::load_gltf(ybot_path());
  const levelset::LevelSet ls = levelset::run_level_set({}, b);
  const auto g = body::global_transforms(b.skeleton, body::Pose::rest(b.skeleton));
  for (const char* name : {"Spine", "Spine1", "Spine2", "LeftArm", "RightArm", "LeftForeArm",
                           "RightForeArm", "Neck"}) {
    const int j = b.skeleton.find(std::string("mixamorig:") + name);
    ASSERT_GE(j, 0) << name;
    EXPECT_LT(ls.phi.sample(g[size_t(j)].translation()), -0.005) << name;
  }
  // Outside: beyond the body's bounds in front, behind, above the shoulders, beside it.
  const auto box = body::bounds(b.mesh);
  const double cx = 0.5 * (box[0] + box[3]);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(cx, 1.2, box[5] + 0.03),
                                  Eigen::Vector3d(cx, 1.2, box[2] - 0.03),
                                  Eigen::Vector3d(cx + 0.35, 1.1, 0.0)}) {
    EXPECT_GT(ls.phi.sample(p), 0.0) << p.transpose();
  }
  // Both signs agree on ybot away from its surface, beyond 5 mm.
  size_t checked = 0;
  const size_t differ = sign_disagreements(b, &checked);
  EXPECT_LE(differ, checked / 10000) << "of " << checked;
  std::printf("ybot: winding and OpenVDB signs differ at %zu of %zu nodes\n", differ, checked);
  // The joints mesh inside the surface mesh leaves no surface inside the body: φ is well
  // below zero in the chest's interior.
  const int chest = b.skeleton.find("mixamorig:Spine2");
  EXPECT_LT(ls.phi.sample(g[size_t(chest)].translation()), -0.05);
}

}  // namespace
}  // namespace kdsm

namespace kdsm {
namespace {

// Small holes and a self-intersecting extra piece must not flip the sign away from them.
TEST(LevelSet, SurvivesSmallHolesAndSelfIntersections) {
  body::Body b = sample::make_mannequin({0.01, 4});
  // Punch holes: drop every triangle within 1.5 cm of two points on the chest and back.
  std::vector<uint32_t> kept;
  const Eigen::Vector3d holes[2] = {{0.0, 1.25, 0.105}, {0.05, 1.15, -0.10}};
  size_t dropped = 0;
  for (size_t f = 0; f < b.mesh.num_triangles(); ++f) {
    const Eigen::Vector3d c = Eigen::Map<const Eigen::Vector3f>(&b.mesh.vertices[3 * b.mesh.triangles[3 * f]]).cast<double>();
    bool near = false;
    for (const auto& h : holes) near = near || (c - h).norm() < 0.015;
    if (near) {
      ++dropped;
      continue;
    }
    kept.insert(kept.end(), &b.mesh.triangles[3 * f], &b.mesh.triangles[3 * f] + 3);
  }
  ASSERT_GT(dropped, 5u);
  // Self-intersection: a closed, outward box poking through the left shoulder, added to
  // the same piece.
  const Eigen::Vector3d lo(0.10, 1.38, -0.04), hi(0.30, 1.52, 0.04);
  const uint32_t base = uint32_t(b.mesh.num_vertices());
  for (int c = 0; c < 8; ++c) {
    b.mesh.vertices.push_back(float(c & 1 ? hi.x() : lo.x()));
    b.mesh.vertices.push_back(float(c & 2 ? hi.y() : lo.y()));
    b.mesh.vertices.push_back(float(c & 4 ? hi.z() : lo.z()));
    for (int k = 0; k < 8; ++k) {
      b.mesh.joints.push_back(0);
      b.mesh.weights.push_back(k == 0 ? 1.0f : 0.0f);
    }
  }
  const uint32_t box[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                               {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : box) kept.insert(kept.end(), {base + t[0], base + t[1], base + t[2]});
  b.mesh.triangles = kept;
  b.pieces[0].num_vertices = uint32_t(b.mesh.num_vertices());
  b.pieces[0].num_triangles = uint32_t(kept.size() / 3);
  auto box_distance = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = (p - 0.5 * (lo + hi)).cwiseAbs() - 0.5 * (hi - lo);
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  };
  const levelset::LevelSet ls = levelset::run_level_set({}, b);
  const levelset::Grid3& g = ls.phi;
  size_t wrong = 0, checked = 0;
  for (int k = 0; k < g.dims.z(); ++k) {
    for (int j = 0; j < g.dims.y(); ++j) {
      for (int i = 0; i < g.dims.x(); ++i) {
        const Eigen::Vector3d p = g.node(i, j, k);
        const double exact = std::min(sample::mannequin_distance(p), box_distance(p));
        if (std::abs(exact) < 0.01) continue;
        if ((p - holes[0]).norm() < 0.05 || (p - holes[1]).norm() < 0.05) continue;
        ++checked;
        wrong += (g.at(i, j, k) < 0) != (exact < 0);
      }
    }
  }
  EXPECT_EQ(wrong, 0u) << "of " << checked << " nodes away from the holes";
}

}  // namespace
}  // namespace kdsm
