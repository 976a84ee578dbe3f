#pragma once
// The closed surface {value < 0} of a grid by marching tetrahedra: every cube split into
// six tets around its main diagonal, the same split everywhere, so neighbouring cubes agree
// on shared faces; edge vertices welded by their grid-node pair; triangles oriented from
// each tet's combinatorics (never from float normals), facing the positive side. Nodes on
// the grid's outer faces should be positive for the surface to close there.
#include <cstdint>
#include <vector>

#include "levelset/grid.h"

namespace kdsm::levelset {

struct Surface {
  std::vector<float> vertices;      // #V×3, metres
  std::vector<uint32_t> triangles;  // #F×3, counter-clockwise seen from the positive side
};

// edge_clamp: the crossing point on a grid edge is kept within [edge_clamp, 1 − edge_clamp]
// of it, so a surface passing near a node does not make needle triangles there (TetGen
// needs that); 0 keeps the exact linear crossing.
Surface marching_tets(const Grid3& grid, double edge_clamp = 0.0);

}  // namespace kdsm::levelset
