#pragma once
// Red/green tetrahedralization of the thickened level set on a body-centred-cubic lattice
// (paper §3; Molino, Bridson, Teran, Fedkiw 2003; Teran et al. 2005; DESIGN.md §3).
//
// Coarse BCC tets (cube size coarse_cube) cover the region. Red refinement splits a tet
// into 8 children by its edge midpoints, the inner octahedron cut along its shortest
// diagonal, which makes the children the BCC tets of the half-size lattice (60° and 90°
// dihedral angles at every level). Tets that may meet the band −band_inside < φ < δ are
// red-refined level by level down to fine_cube. Closure: a leaf whose split edges are not
// one edge or the three edges of one face, or whose split edge is split again, is red-
// refined too, until every leaf is one of those patterns; then the leaves are emitted,
// green-split into 2 (one edge) or 4 (one face) children. A green tet is never refined:
// refinement only ever acts on red tets, so its red parent is refined instead.
//
// Kept: leaves with a corner inside the thickened region (φ_t < keep_band) whose centroid
// lies in the region box. All arithmetic on lattice points is in integers (positions are
// multiples of fine_cube / 4), so the mesh is exactly conforming and deterministic.
#include "levelset/level_set.h"
#include "tetmesh/tet_mesh.h"

namespace kdsm::tetmesh {

struct RedGreenConfig {
  double fine_cube = 0.02;    // BCC cube size at the finest level (long edge), metres
  int levels = 3;             // coarse cube = fine_cube · 2^levels
  double band_inside = 0.01;  // refine down to where φ > −band_inside inside the body
  double keep_band = 0.0;     // keep a leaf when its smallest corner φ_t < keep_band
};

struct RedGreenStats {
  size_t red_refined = 0;      // red refinements in total
  size_t closure_refined = 0;  // of which forced by the closure
  size_t green_one_edge = 0, green_one_face = 0;  // leaves emitted as 2 / 4 green tets
  std::vector<size_t> tets_per_level;
};

TetMesh run_red_green(const RedGreenConfig& config, const levelset::LevelSet& level_set,
                      RedGreenStats* stats = nullptr);

}  // namespace kdsm::tetmesh
