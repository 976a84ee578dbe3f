#pragma once
// The Poisson morph's Laplacians (DESIGN.md §6; paper §6) over the cloth's edges, read off
// its connectivity (mesh/topology.h), for the Jacobi kernel (kernels/poisson_jacobi.h).
// Each vertex's neighbours are ascending. Both throw kdsm::Error (stage "morph", kInput)
// for triangles that are not a manifold surface.
#include <cstdint>
#include <span>

#include "kernels/poisson_jacobi.h"

namespace kdsm::embed {

// Uniform (w = 1) weights over the edges of triangles #F×3 on #V vertices.
kernels::PoissonJacobiSystem uniform_laplacian(std::span<const uint32_t> triangles, size_t num_vertices);

// Cotangent weights w_ij = ½ (cot α + cot β) of the angles opposite each edge, over
// vertices #V×3 (metres) and triangles #F×3, clamped to ≥ `floor`: a weight must be
// non-negative for Jacobi to converge, and obtuse angle pairs make cotangents negative.
kernels::PoissonJacobiSystem cotangent_laplacian(std::span<const float> vertices, std::span<const uint32_t> triangles,
                                                 float floor = 1e-3f);

}  // namespace kdsm::embed
