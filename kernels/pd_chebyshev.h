#pragma once
// The cloth simulator's global step (src/sim/cloth_sim.h): projective dynamics (Bouaziz et
// al. 2014) solves, every local/global iteration, one sparse symmetric positive-definite
// system per coordinate with the same matrix,
//
//   (A + E) x = b,   A = M/h² + Σ_constraints w SᵀS  (#V×#V, constant per cloth and h),
//                    E = diag(e) ≥ 0  (pins and contacts: change every iteration),
//
// here by preconditioned Chebyshev iteration (Saad, Iterative Methods for Sparse Linear
// Systems, Alg. 12.1; Wang 2015's Chebyshev-accelerated Jacobi for PD, with the eigenvalue
// interval from bounds instead of a tuned ρ): the Jacobi preconditioner D = diag(A + E), and
// the interval [lower, upper] holding every eigenvalue of D⁻¹(A + E) for every e ≥ 0:
//   lower = min_i (m_i/h²) / a_ii  (A ⪰ M/h²),  upper = max_i (a_ii + Σ_j≠i |a_ij|) / a_ii (Gershgorin),
// both only improve when e grows. Each iteration is one sparse product per vertex: no
// factorisation, the same arithmetic on every vertex — the shape of a Vulkan twin.
//
// The slowest mode of Jacobi-type iterations on this matrix is the uniform translation (the
// membrane and bending terms do not resist it, so its eigenvalue is the lower bound): a
// falling or sliding cloth would lag behind. Before and after the Chebyshev steps a coarse
// correction over the three translations solves that mode exactly (two-level, Galerkin:
// x += t·1, t = Σ residual / Σ entries of A + E; two reductions, also data-parallel).
//
// This file is the CPU oracle (pd_chebyshev_cpu.cpp, OpenMP over vertices, the same bytes
// for any thread count).
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::kernels {

// Below this many vertices the CPU loops run on the calling thread: a parallel region costs
// more than the work (and far more when the cores are shared).
inline constexpr size_t kPdParallelVertices = 4096;

struct PdChebyshevSystem {
  std::vector<uint32_t> offsets;     // #V+1: vertex i's off-diagonal entries [offsets[i], offsets[i+1])
  std::vector<uint32_t> neighbours;  // column of each entry (j ≠ i), symmetric pattern
  std::vector<float> values;         // a_ij of each entry
  std::vector<float> diagonal;       // #V: a_ii
  double lower = 0, upper = 0;       // the eigenvalue interval of D⁻¹(A + E) (see above)
  size_t num_vertices() const { return diagonal.size(); }
};

// Checks a system: offsets non-decreasing from 0 to #entries, columns < #V and ≠ i, finite
// values, positive diagonal, 0 < lower ≤ 1 ≤ upper. Throws kdsm::Error (stage "sim",
// kInput) naming the first problem.
void validate_pd_system(const PdChebyshevSystem& system);

// `iterations` Chebyshev steps on (A + diag(extra)) x = b from the guess in x. x and b:
// #V×3 (metres and the matching right-hand side), extra #V (≥ 0) or empty for none.
// Unchecked: validate the system once with validate_pd_system.
void pd_chebyshev_cpu(const PdChebyshevSystem& system, std::span<const float> extra, std::span<const float> b,
                      std::span<float> x, uint32_t iterations);

// The residual's largest |(A + diag(extra)) x − b| over vertices and coordinates, in double.
double pd_residual(const PdChebyshevSystem& system, std::span<const float> extra, std::span<const float> b,
                   std::span<const float> x);

}  // namespace kdsm::kernels
