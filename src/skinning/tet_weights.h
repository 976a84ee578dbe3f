#pragma once
// Skinning weights of the KDSM's tet vertices (DESIGN.md §4).
//
// Vertices inside the body or within `near_distance` outside it take the weights of the
// nearest body surface point (the body's vertex weights interpolated barycentrically
// there). The rest get harmonic weights: per joint, the solution of a Laplace equation on
// the tet mesh's edge graph (edge weights 1/length²) with the near vertices as Dirichlet
// values, so weights vary smoothly through the air between limbs (armpits) instead of
// jumping where the nearest surface point does. The graph Laplacian has positive edge
// weights, so the solution keeps a maximum principle: weights stay in [0, 1] and rows sum
// to 1. Finally the K largest are kept and renormalised. The Laplace systems share one
// sparse Cholesky factor (CHOLMOD, supernodal), solved for every joint at once.
#include <cstdint>
#include <vector>

#include "body/body.h"
#include "levelset/level_set.h"
#include "tetmesh/tet_mesh.h"

namespace kdsm::skinning {

struct TetWeightsConfig {
  double near_distance = 0.01;  // φ below this (metres) takes nearest-surface weights
  // > 0: only the shell −shell < φ < near_distance takes them; deeper vertices are
  // harmonic too (metres). 0: every vertex inside the body takes them.
  double shell = 0.0;
  uint32_t influences = 4;      // K kept, 1..8
};

struct TetWeights {
  std::vector<uint32_t> joints;  // #V×K
  std::vector<float> weights;    // #V×K, rows sum to 1, decreasing
  uint32_t influences = 0;
  size_t near_vertices = 0, harmonic_vertices = 0;
};

TetWeights run_tet_weights(const TetWeightsConfig& config, const tetmesh::TetMesh& mesh,
                           const body::Body& body, const levelset::LevelSet& level_set);

}  // namespace kdsm::skinning
