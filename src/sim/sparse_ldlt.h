#pragma once
// The global step's direct solve (cloth_sim.h): a sparse LDLᵀ factor of a symmetric
// positive-definite matrix (Eigen's SimplicialLDLT, AMD ordering), solved for the three
// coordinates at once.
//
// Eigen's own solve takes a right-hand side column by column, so it reads the factor six
// times a solve (forward and back, per coordinate); here the three columns are interleaved
// (#n×3, row-major) and each triangular sweep reads L once: a third of the bytes, the
// same arithmetic in the same order per coordinate (tests/test_sim.cpp holds it to
// Eigen's solve).
#include <Eigen/Sparse>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::sim {

class SparseLdlt3 {
 public:
  // Throws kdsm::Error (stage "sim", kInternal) when `a` has no LDLᵀ factor.
  explicit SparseLdlt3(const Eigen::SparseMatrix<double>& a);

  size_t size() const { return inv_diag_.size(); }
  size_t nonzeros() const { return value_.size(); }  // of L below its unit diagonal
  // x: #n×3 (row i = the three right-hand sides' entries i), overwritten by A⁻¹x; work: a
  // scratch buffer (resized). Thread-safe for distinct x and work: one factor serves
  // every copy of a simulation.
  void solve(std::span<double> x, std::vector<double>& work) const;

 private:
  // L, D⁻¹ and Lᵀ applied to y (#n×3, permuted) in place, over the rows' index type.
  template <class Row>
  void sweep(double* y, const Row* row) const;

  std::vector<int> perm_;            // row i of P·b is b[perm_⁻¹ …]: (P·b)[perm_[i]] = b[i]
  // L strictly below its diagonal, column by column; the rows as 16-bit indices when they
  // fit (a cloth of under 65 536 vertices): the solve streams the factor, and 10 bytes an
  // entry instead of 12 is a sixth less to read.
  std::vector<int> start_, row_;
  std::vector<uint16_t> row16_;
  std::vector<double> value_, inv_diag_;
};

}  // namespace kdsm::sim
