#pragma once
// The alternative mesher (--mesher tetgen; DESIGN.md §3): the surface of the thickened
// level set {φ_t < 0} inside the region box (marching tetrahedra on φ_t resampled at
// surface_spacing, crossings kept off the grid nodes, capped flat at the box), cleaned of
// degenerate triangles, tetrahedralized by TetGen with
// quality switches `pq<radius_edge>/<min_dihedral>a<max_volume>zQ`.
//
// TetGen is AGPL-3: this file is compiled only with -DKDSM_WITH_TETGEN=ON, and a binary
// built so is under the AGPL (see the README).
#include "levelset/level_set.h"
#include "tetmesh/tet_mesh.h"

namespace kdsm::tetmesh {

struct TetgenConfig {
  double surface_spacing = 0.02;  // grid step of the extracted surface, metres
  double max_volume = 0.0;     // m³; 0: a regular tet with surface_spacing edges
  double radius_edge = 1.414;  // radius-edge ratio bound (q)
  double min_dihedral = 10.0;  // degrees (q…/…)
};

TetMesh run_tetgen(const TetgenConfig& config, const levelset::LevelSet& level_set);

}  // namespace kdsm::tetmesh
