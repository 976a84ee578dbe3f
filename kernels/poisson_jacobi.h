#pragma once
// The Poisson morph's linear solve (paper §6 "Hybrid Method"; DESIGN.md §6): a Laplace
// equation on the cloth mesh for a 3-vector field δ, with Dirichlet values at the vertices
// whose value is known,
//
//   Σ_j w_ij (δ_j − δ_i) = 0   at every free vertex i,   δ_i given at every fixed vertex,
//
// by weighted Jacobi sweeps: δ_i ← (1 − ω) δ_i + ω Σ_j w_ij δ_j / Σ_j w_ij (free vertices
// only; fixed ones never change). Weights are any non-negative symmetric w_ij (uniform or
// clamped cotangent). The CPU oracle is here; a Vulkan twin comes with issue 6.
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::kernels {

struct JacobiSystem {
  std::vector<uint32_t> offsets;  // #V+1: vertex i's neighbours are [offsets[i], offsets[i+1])
  std::vector<uint32_t> neighbours;
  std::vector<float> weights;     // w_ij ≥ 0, one per neighbour entry
  std::vector<uint8_t> fixed;     // #V: 1 = Dirichlet
  size_t num_vertices() const { return fixed.size(); }
};

// Uniform (w = 1) weights over the edges of triangles #F×3 on #V vertices.
JacobiSystem uniform_laplacian(std::span<const uint32_t> triangles, size_t num_vertices);

struct JacobiParams {
  float omega = 0.9f;        // damping of each sweep
  float tolerance = 1e-6f;   // stop when the largest change of a sweep is below this
  uint32_t check_every = 8;  // sweeps between convergence checks
  uint32_t max_sweeps = 20000;
};

struct JacobiReport {
  uint32_t sweeps = 0;
  float last_change = 0;  // largest |δ change| of the last checked sweep
  bool converged = false;
};

// Sweeps x (#V×3, in place: fixed entries hold their values, free ones the initial guess).
JacobiReport jacobi_cpu(const JacobiSystem& system, std::span<float> x, const JacobiParams& params);

}  // namespace kdsm::kernels
