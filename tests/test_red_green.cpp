// Red/green BCC tetrahedralization (src/tetmesh/red_green.h) of the mannequin's thickened
// upper body: conforming, positive volumes, BCC angles, coverage, determinism.
#include <gtest/gtest.h>

#include <map>

#include "levelset/level_set.h"
#include "sample/mannequin.h"
#include "tests/kdsm_fixture.h"
#include "tetmesh/red_green.h"
#include "tetmesh/tet_locator.h"

namespace kdsm {
namespace {

using Built = test::MannequinMesh;
const Built& built() { return test::mannequin_mesh(); }

TEST(RedGreen, SizeIsInTheDefaultRange) {
  const Built& b = built();
  std::printf("red/green: %zu vertices, %zu tets; %zu red refinements (%zu by closure), %zu + %zu green leaves\n",
              b.mesh.num_vertices(), b.mesh.num_tets(), b.stats.red_refined,
              b.stats.closure_refined, b.stats.green_one_edge, b.stats.green_one_face);
  for (size_t l = 0; l < b.stats.tets_per_level.size(); ++l) {
    std::printf("  level %zu: %zu tets\n", l, b.stats.tets_per_level[l]);
  }
  EXPECT_GE(b.mesh.num_tets(), 50000u);
  EXPECT_LE(b.mesh.num_tets(), 600000u);  // δ = 12 cm: ~458k (README)
  // Refinement reached the finest level in the band and left coarser tets inside.
  EXPECT_GT(b.stats.tets_per_level.back(), b.mesh.num_tets() / 2);
  size_t coarser = 0;
  for (size_t l = 0; l + 1 < b.stats.tets_per_level.size(); ++l) coarser += b.stats.tets_per_level[l];
  EXPECT_GT(coarser, 0u);
  // Every tet with a corner in the band where cloth lives (−δ − 1 cm < φ_t < 0) is at
  // the finest level.
  size_t band = 0, band_coarse = 0;
  const int finest = int(b.stats.tets_per_level.size()) - 1;
  for (size_t t = 0; t < b.mesh.num_tets(); ++t) {
    bool in_band = false;
    for (int c = 0; c < 4; ++c) {
      const double phi_t = b.ls.thickened(Eigen::Map<const Eigen::Vector3f>(&b.mesh.vertices[3 * b.mesh.tets[4 * t + size_t(c)]]).cast<double>());
      in_band = in_band || (phi_t < 0 && phi_t > -b.ls.thickness - 0.01);
    }
    band += in_band;
    band_coarse += in_band && b.mesh.levels[t] != finest;
  }
  EXPECT_EQ(band_coarse, 0u) << "of " << band << " band tets";
}

TEST(RedGreen, IsConformingWithAClosedBoundary) {
  const tetmesh::TetMesh& m = built().mesh;
  const auto faces = test::face_counts(m);
  size_t over = 0;
  std::map<std::pair<uint32_t, uint32_t>, int> boundary_edges;
  for (const auto& [f, count] : faces) {
    if (count > 2) ++over;
    if (count == 1) {
      ++boundary_edges[{f[0], f[1]}];
      ++boundary_edges[{f[1], f[2]}];
      ++boundary_edges[{f[0], f[2]}];
    }
  }
  EXPECT_EQ(over, 0u) << "faces in more than two tets";
  // A hanging node (T-junction) leaves boundary faces that do not close up around it.
  size_t open = 0;
  for (const auto& [e, count] : boundary_edges) open += count % 2;
  EXPECT_EQ(open, 0u) << "boundary edges in an odd number of boundary faces";
}

TEST(RedGreen, RestTetsArePositiveWithBccAngles) {
  const tetmesh::TetMesh& m = built().mesh;
  const tetmesh::TetQuality q = tetmesh::quality(m);
  EXPECT_EQ(q.inverted, 0u);
  EXPECT_GT(q.min_volume, 0.0);
  double red_min = 180, red_max = 0, green_min = 180, green_max = 0;
  for (size_t t = 0; t < m.num_tets(); ++t) {
    for (double a : tetmesh::dihedral_angles(m, t)) {
      (m.green[t] ? green_min : red_min) = std::min(m.green[t] ? green_min : red_min, a);
      (m.green[t] ? green_max : red_max) = std::max(m.green[t] ? green_max : red_max, a);
    }
  }
  std::printf("dihedral angles: red [%.2f, %.2f], green [%.2f, %.2f] degrees\n", red_min, red_max,
              green_min, green_max);
  // Red tets are BCC tets at every level: exactly 60° and 90° (float positions: ±0.01°).
  EXPECT_NEAR(red_min, 60.0, 0.01);
  EXPECT_NEAR(red_max, 90.0, 0.01);
  // Green tets halve or quarter a BCC tet: their dihedral angles lie in [30°, 116.57°]
  // (180° − atan 2); a wrong split or a split of a green tet would fall outside.
  EXPECT_GE(green_min, 30.0 - 0.01);
  EXPECT_LE(green_max, 116.57 + 0.01);
}

TEST(RedGreen, CoversTheThickenedRegionAndTheBody) {
  const Built& b = built();
  const tetmesh::TetLocator locator(b.mesh);
  const levelset::Grid3& g = b.ls.phi;
  const double h = g.spacing;
  size_t missing = 0, checked = 0;
  for (int k = 0; k < g.dims.z(); ++k) {
    for (int j = 0; j < g.dims.y(); ++j) {
      for (int i = 0; i < g.dims.x(); ++i) {
        const Eigen::Vector3d p = g.node(i, j, k);
        if ((p.array() < b.ls.region_min.array() + h).any() || (p.array() > b.ls.region_max.array() - h).any()) continue;
        if (g.at(i, j, k) - b.ls.thickness >= -h) continue;
        ++checked;
        missing += locator.locate(p, 1e-6) < 0;
      }
    }
  }
  EXPECT_EQ(missing, 0u) << "of " << checked << " grid points with φ_t < −h";
  // Every body vertex inside the region lies in the mesh.
  const body::BodyMesh& bm = b.body.mesh;
  size_t body_missing = 0, body_checked = 0;
  for (size_t v = 0; v < bm.num_vertices(); ++v) {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&bm.vertices[3 * v]).cast<double>();
    if ((p.array() < b.ls.region_min.array() + 0.01).any() || (p.array() > b.ls.region_max.array() - 0.01).any()) continue;
    ++body_checked;
    body_missing += locator.locate(p, 1e-6) < 0;
  }
  EXPECT_EQ(body_missing, 0u) << "of " << body_checked << " body vertices in the region";
  EXPECT_GT(body_checked, 10000u);
}

TEST(RedGreen, IsDeterministic) {
  const Built& b = built();
  const tetmesh::TetMesh again = tetmesh::run_red_green({}, b.ls);
  EXPECT_EQ(again.vertices, b.mesh.vertices);
  EXPECT_EQ(again.tets, b.mesh.tets);
}

}  // namespace
}  // namespace kdsm
