// The TetGen mesher (src/tetmesh/tetgen_mesher.h; built with KDSM_WITH_TETGEN): a valid,
// conforming mesh of the thickened region that contains the body.
#include <gtest/gtest.h>

#include <map>

#include "levelset/level_set.h"
#include "sample/mannequin.h"
#include "tests/kdsm_fixture.h"
#include "tetmesh/tet_locator.h"
#include "tetmesh/tetgen_mesher.h"

namespace kdsm {
namespace {

TEST(Tetgen, MeshesTheThickenedRegionValidly) {
  const body::Body body = sample::make_mannequin();
  const levelset::LevelSet ls = levelset::run_level_set({}, body);
  tetmesh::TetgenConfig config;
  config.surface_spacing = 0.04;
  const tetmesh::TetMesh m = tetmesh::run_tetgen(config, ls);
  const tetmesh::TetQuality q = tetmesh::quality(m);
  std::printf("tetgen: %zu tets, %zu vertices, dihedral %.2f–%.2f°\n", m.num_tets(), m.num_vertices(),
              q.min_dihedral_deg, q.max_dihedral_deg);
  EXPECT_EQ(q.inverted, 0u);
  EXPECT_GT(m.num_tets(), 10000u);
  const auto faces = test::face_counts(m);
  size_t over = 0;
  for (const auto& [f, count] : faces) over += count > 2;
  EXPECT_EQ(over, 0u);
  // The body surface inside the region (away from the flat caps) is inside the mesh.
  const tetmesh::TetLocator locator(m);
  size_t missing = 0, checked = 0;
  for (size_t v = 0; v < body.mesh.num_vertices(); v += 5) {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&body.mesh.vertices[3 * v]).cast<double>();
    if ((p.array() < ls.region_min.array() + 0.05).any() || (p.array() > ls.region_max.array() - 0.05).any()) continue;
    ++checked;
    missing += locator.locate(p, 1e-6) < 0;
  }
  EXPECT_EQ(missing, 0u) << "of " << checked;
}

}  // namespace
}  // namespace kdsm
