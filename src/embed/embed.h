#pragma once
// Embedding cloth in the KDSM and Method 1 (paper §5–6; DESIGN.md §5–6).
//
//   rest embedding   each rest cloth vertex u^{m_o} gets a parent tet of the rest KDSM and
//                    barycentrics λ^{m_o}: the deepest candidate (largest minimum
//                    barycentric). A point in no tet (outside the KDSM) takes the tet of
//                    largest minimum barycentric among those whose boxes, thickened by
//                    growing margins (2, 4, … 64 cm), hold it, the one whose barycentrics
//                    clamped to ≥ 0 and renormalised give the point nearest to it: counted
//                    and reported as clamped.
//   Method 1         per pose, the GT vertex's candidates among the deformed tets are
//                    pruned to distinct parents (kernels/point_in_tet.h) and one survivor
//                    is chosen at random — seeded by (seed, pose, vertex), so reproducible
//                    and independent of threads and backend. u^m = Σ λ_k v_k^m (rest
//                    positions), d = u^m − u^{m_o}, with the chosen parent's λ recomputed in
//                    double (the float query found the parents). A vertex with no candidate is undefined
//                    (NaN), counted, and left to the hybrid method.
#include <cstdint>
#include <span>
#include <vector>

#include "kernels/point_in_tet.h"
#include "tetmesh/tet_mesh.h"

namespace kdsm::embed {

struct Embedding {
  std::vector<uint32_t> tet;  // #P parent tet
  std::vector<float> bary;    // #P×4
  size_t clamped = 0;         // points outside every tet, embedded in a nearby one clamped
};

// points #P×3 in the frame of `vertices` (#V×3; the rest KDSM for the rest embedding).
// The kernel must have the mesh set (set_mesh with mesh.tets and its BVH).
Embedding embed_points(kernels::PointInTetKernel& kernel, std::span<const uint32_t> tets,
                       std::span<const float> vertices, std::span<const float> points,
                       const kernels::PointInTetParams& params = {});
// Several point sets against the same vertices in one batched query per pass
// (PointInTetKernel::run_batch: on Vulkan the vertices go up once), each embedded exactly
// as embed_points would.
std::vector<Embedding> embed_points_batch(kernels::PointInTetKernel& kernel, std::span<const uint32_t> tets,
                                          std::span<const float> vertices,
                                          std::span<const std::span<const float>> point_sets,
                                          const kernels::PointInTetParams& params = {});

// Σ λ_k v_k for each embedded point: #P×3.
std::vector<float> apply_embedding(const Embedding& e, std::span<const uint32_t> tets,
                                   std::span<const float> vertices);

struct PoseStats {
  size_t inverted_tets = 0;  // deformed tets of signed volume ≤ 0
  size_t candidates[3] = {0, 0, 0};  // vertices with 0, 1, several candidates
  size_t parents[3] = {0, 0, 0};     // … with 0, 1, several parents after pruning
  size_t largest_list = 0;           // most candidates of one vertex
};

struct Method1Result {
  std::vector<float> um;          // #P×3 material-space positions (NaN: undefined)
  std::vector<float> d;           // #P×3 u^m − u^{m_o} (NaN: undefined)
  std::vector<uint32_t> parent;   // #P chosen parent tet (UINT32_MAX: undefined)
  std::vector<float> parent_bary;  // #P×4 its barycentrics in the deformed tet (from double)
  PoseStats stats;
  kernels::TetCandidates parents;  // every vertex's surviving parents (for the hybrid)
};

// One pose. rest_vertices / deformed_vertices: #V×3 of the KDSM at rest and in the pose;
// gt #P×3 the GT cloth in the pose; rest_cloth #P×3 its rest positions u^{m_o}.
Method1Result run_method1(kernels::PointInTetKernel& kernel, std::span<const uint32_t> tets,
                          std::span<const float> rest_vertices,
                          std::span<const float> deformed_vertices, std::span<const float> gt,
                          std::span<const float> rest_cloth, uint64_t seed, uint64_t pose,
                          const kernels::PointInTetParams& params = {});

// The same from the pose's point-in-tet answer already found (`found`: the candidates'
// counts, the pruned parents of gt in the deformed KDSM and its inverted-tet count, e.g. one
// pose of a run_batch that asked for them); moves its parents into the result.
// deformed_vertices is read at the parents' corners only: a host copy that holds just those
// (methods.h, where the skinned KDSM stays on the device) gives the same result.
Method1Result method1_from(kernels::PointInTetResult&& found, std::span<const uint32_t> tets,
                           std::span<const float> rest_vertices, std::span<const float> deformed_vertices,
                           std::span<const float> gt, std::span<const float> rest_cloth, uint64_t seed,
                           uint64_t pose);

// Barycentrics l[4] of p (3 floats) in tet `tet` (4 vertex indices into vertices #V×3), in
// double by Cramer's rule on the edges from its first vertex.
void barycentric_double(const uint32_t* tet, std::span<const float> vertices, const float* p,
                        double* l);


}  // namespace kdsm::embed
